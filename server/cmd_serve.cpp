// `semmap serve`: the semmapd daemon behind the CLI (same flags, config and signals).
#include "server/cli.hpp"
#include "server/daemon.hpp"

namespace semmap {
namespace {

int runServe(const std::vector<std::string>& args) { return daemon::runDaemonCommand(args, "semmap serve"); }

const cli::Registrar kRegisterServe{{"serve", "Serve a map over HTTP and map live (same as semmapd)", runServe}};

}  // namespace
}  // namespace semmap
