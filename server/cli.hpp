#pragma once
// The `semmap` command line: one binary, subcommands registered from their own files.
//
// A subcommand file defines `int runX(const std::vector<std::string>& args)` and registers it:
//   static const semmap::cli::Registrar kReg{{"inspect", "Show what a dataset holds", runInspect}};
// Exit codes: 0 success, 1 runtime failure (semmap::Error), 2 usage error.
#include <cstddef>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace semmap {
class SemanticMap;
struct MapOptions;
}  // namespace semmap

namespace semmap::cli {

/// Reports the damage a map repairs as it reads (MapOptions::on_warning) on stderr, as
/// "semmap: map: ..." lines, so that a command never repairs silently.
void reportMapWarnings(MapOptions& options);
/// Opens a map that must exist (a missing file is Error kNotFound; nothing is created), with
/// its repairs reported on stderr.
std::unique_ptr<SemanticMap> openExistingMap(const std::string& path);

struct Command {
  std::string name;
  std::string summary;
  std::function<int(const std::vector<std::string>&)> run;
};

/// All registered commands, by name.
std::map<std::string, Command>& commands();

struct Registrar {
  explicit Registrar(Command c) { commands()[c.name] = std::move(c); }
};

/// A mistake in the command line (unknown flag, missing value, bad number): exit code 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Small declarative flag parser that writes --help from what it was told.
class ArgParser {
 public:
  ArgParser(std::string command, std::string description);

  /// A positional argument, in order of declaration.
  ArgParser& positional(const std::string& name, const std::string& help, bool required = true);
  /// `--name VALUE`. `default_value` shown in help and returned by get() when absent.
  ArgParser& option(const std::string& name, const std::string& value_name, const std::string& help,
                    std::optional<std::string> default_value = std::nullopt);
  /// `--name` with no value.
  ArgParser& flag(const std::string& name, const std::string& help);
  /// Free text appended to --help (examples, notes).
  ArgParser& epilog(const std::string& text);

  /// Parses; returns false when --help was asked for (help already printed to stdout).
  /// Throws UsageError on unknown flags, missing values or missing positionals.
  bool parse(const std::vector<std::string>& args);

  std::string help() const;
  bool has(const std::string& name) const;
  /// Value of an option or positional; throws UsageError when absent without default.
  std::string get(const std::string& name) const;
  std::optional<std::string> maybe(const std::string& name) const;
  long long getInt(const std::string& name) const;
  double getDouble(const std::string& name) const;
  /// Comma-separated doubles, e.g. "--at 1.5,2,0"; `min_count`..`max_count` values.
  std::vector<double> getDoubles(const std::string& name, std::size_t min_count, std::size_t max_count) const;

 private:
  struct Spec {
    std::string name, value_name, help;
    std::optional<std::string> default_value;
    bool is_flag = false, is_positional = false, required = false;
  };
  std::string command_, description_, epilog_;
  std::vector<Spec> specs_;
  std::map<std::string, std::string> values_;
  const Spec* findSpec(const std::string& name) const;
};

/// Takes every `name VALUE` / `name=VALUE` out of `args` and returns the values in order.
/// ArgParser keeps the last value of a repeated option, so repeatable options are taken out
/// first; the last one is put back for the parser's checks and --help.
std::vector<std::string> takeRepeated(std::vector<std::string>& args, const std::string& name);

/// The items of a comma-separated flag value ("a,b,,c" → a, b, c: empty items are dropped).
std::vector<std::string> splitCommaList(const std::string& text);

/// The vote-segmentation flags of `semmap eval` and `semmap label` (--segment-k K,
/// --segment-min PX), or nullopt where absent; for LabellerOptions::overrideSegmentation.
std::optional<double> segmentKFlag(const ArgParser& p);
std::optional<int> segmentMinFlag(const ArgParser& p);

/// Progress on stderr for long work: a bar redrawn in place on a terminal, a line every 10 %
/// otherwise (logs, CI). Thread-compatible (one owner).
class Progress {
 public:
  Progress(std::string label, std::size_t total);
  ~Progress();
  void tick(std::size_t n = 1);
  void set(std::size_t done);
  void finish();

 private:
  std::string label_;
  std::size_t total_, done_ = 0;
  int last_decile_ = -1;
  bool tty_, finished_ = false;
  double start_s_;
  int uncaught_at_start_;  // an error unwinding through the destructor prints where work stopped
  void draw();
};

}  // namespace semmap::cli
