// semmap — command-line tools: inspect, render, record, train, eval, ingest, query, export,
// map-info, serve, calibrate. Each subcommand lives in its own cmd_*.cpp and registers itself.
#include <iostream>

#include "pipeline/error.hpp"
#include "server/cli.hpp"
#include "server/version.hpp"

namespace {

void printUsage() {
  std::cout << "usage: semmap <command> [arguments] [--help]\n\n"
               "Semantic mapping for mobile robots in cities (Posner, Schroeter & Newman, RAS 2008).\n\n"
               "commands:\n";
  for (const auto& [name, cmd] : semmap::cli::commands())
    std::cout << "  " << name << std::string(name.size() < 12 ? 12 - name.size() : 1, ' ') << cmd.summary << "\n";
  std::cout << "\nRun 'semmap <command> --help' for a command's options.\n";
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    printUsage();
    return 2;
  }
  const std::string name = argv[1];
  if (name == "--help" || name == "-h" || name == "help") {
    printUsage();
    return 0;
  }
  if (name == "--version" || name == "version") {
    std::cout << "semmap " << semmap::kVersion << "\n";
    return 0;
  }
  auto& cmds = semmap::cli::commands();
  auto it = cmds.find(name);
  if (it == cmds.end()) {
    std::cerr << "semmap: unknown command '" << name << "'\n\n";
    printUsage();
    return 2;
  }
  std::vector<std::string> args(argv + 2, argv + argc);
  try {
    return it->second.run(args);
  } catch (const semmap::cli::UsageError& e) {
    std::cerr << "semmap " << name << ": " << e.what() << "\n";
    return 2;
  } catch (const semmap::Error& e) {
    std::cerr << "semmap " << name << ": error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "semmap " << name << ": unexpected error: " << e.what() << "\n";
    return 1;
  }
}
