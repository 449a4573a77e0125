// semmapd — the live semantic-mapping server (see server/daemon.hpp). `semmap serve` is the
// same daemon behind the CLI.
#include <iostream>

#include "pipeline/error.hpp"
#include "server/cli.hpp"
#include "server/daemon.hpp"

int main(int argc, char** argv) {
  const std::vector<std::string> args(argv + 1, argv + argc);
  try {
    return semmap::daemon::runDaemonCommand(args, "semmapd");
  } catch (const semmap::cli::UsageError& e) {
    std::cerr << "semmapd: " << e.what() << "\n";
    return 2;
  } catch (const semmap::Error& e) {
    std::cerr << "semmapd: error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "semmapd: unexpected error: " << e.what() << "\n";
    return 1;
  }
}
