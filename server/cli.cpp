#include "server/cli.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "mapstore/semantic_map.hpp"
#include "pipeline/error.hpp"

namespace semmap::cli {

void reportMapWarnings(MapOptions& options) {
  options.on_warning = [](const std::string& message) { std::cerr << "semmap: map: " << message << std::endl; };
}

std::unique_ptr<SemanticMap> openExistingMap(const std::string& path) {
  if (!std::filesystem::exists(path)) throw Error(ErrorKind::kNotFound, path, "no such map");
  MapOptions options;
  options.create_if_missing = false;
  reportMapWarnings(options);
  return SemanticMap::open(path, options);
}

std::map<std::string, Command>& commands() {
  static std::map<std::string, Command> registry;
  return registry;
}

ArgParser::ArgParser(std::string command, std::string description)
    : command_(std::move(command)), description_(std::move(description)) {
  flag("--help", "show this help and exit");
}

ArgParser& ArgParser::positional(const std::string& name, const std::string& help, bool required) {
  Spec s;
  s.name = name;
  s.help = help;
  s.is_positional = true;
  s.required = required;
  specs_.push_back(s);
  return *this;
}

ArgParser& ArgParser::option(const std::string& name, const std::string& value_name, const std::string& help,
                             std::optional<std::string> default_value) {
  Spec s;
  s.name = name;
  s.value_name = value_name;
  s.help = help;
  s.default_value = std::move(default_value);
  specs_.push_back(s);
  return *this;
}

ArgParser& ArgParser::flag(const std::string& name, const std::string& help) {
  Spec s;
  s.name = name;
  s.help = help;
  s.is_flag = true;
  specs_.push_back(s);
  return *this;
}

ArgParser& ArgParser::epilog(const std::string& text) {
  epilog_ = text;
  return *this;
}

const ArgParser::Spec* ArgParser::findSpec(const std::string& name) const {
  for (const auto& s : specs_)
    if (s.name == name) return &s;
  return nullptr;
}

bool ArgParser::parse(const std::vector<std::string>& args) {
  std::size_t next_positional = 0;
  std::vector<const Spec*> positionals;
  for (const auto& s : specs_)
    if (s.is_positional) positionals.push_back(&s);
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (arg == "--help" || arg == "-h") {
      std::cout << help();
      return false;
    }
    if (arg.size() > 2 && arg.rfind("--", 0) == 0) {
      const auto eq = arg.find('=');
      const bool inline_value = eq != std::string::npos;
      const std::string a = inline_value ? arg.substr(0, eq) : arg;
      std::string value = inline_value ? arg.substr(eq + 1) : std::string();
      const Spec* s = findSpec(a);
      if (!s || s->is_positional) throw UsageError("unknown option '" + a + "' (see '" + command_ + " --help')");
      if (s->is_flag) {
        if (inline_value) throw UsageError("option '" + a + "' takes no value");
        values_.insert_or_assign(a, std::string(1, '1'));
      } else {
        if (!inline_value) {
          if (i + 1 >= args.size()) throw UsageError("option '" + a + "' needs a value " + s->value_name);
          value = args[++i];
        }
        values_[a] = value;
      }
    } else {
      if (next_positional >= positionals.size())
        throw UsageError("unexpected argument '" + arg + "' (see '" + command_ + " --help')");
      values_[positionals[next_positional++]->name] = arg;
    }
  }
  for (std::size_t p = next_positional; p < positionals.size(); ++p)
    if (positionals[p]->required) throw UsageError("missing argument " + positionals[p]->name + " (see '" + command_ + " --help')");
  return true;
}

std::string ArgParser::help() const {
  std::ostringstream out;
  out << "usage: " << command_;
  for (const auto& s : specs_)
    if (s.is_positional) out << ' ' << (s.required ? s.name : "[" + s.name + "]");
  out << " [options]\n\n" << description_ << "\n";
  bool any_pos = false;
  for (const auto& s : specs_)
    if (s.is_positional) {
      if (!any_pos) out << "\narguments:\n";
      any_pos = true;
      out << "  " << s.name << std::string(s.name.size() < 22 ? 22 - s.name.size() : 1, ' ') << s.help << "\n";
    }
  out << "\noptions:\n";
  for (const auto& s : specs_) {
    if (s.is_positional) continue;
    std::string left = s.name + (s.is_flag ? "" : " " + s.value_name);
    out << "  " << left << std::string(left.size() < 22 ? 22 - left.size() : 1, ' ') << s.help;
    if (s.default_value) out << " (default: " << *s.default_value << ")";
    out << "\n";
  }
  if (!epilog_.empty()) out << "\n" << epilog_ << "\n";
  return out.str();
}

bool ArgParser::has(const std::string& name) const { return values_.count(name) > 0; }

std::optional<std::string> ArgParser::maybe(const std::string& name) const {
  if (auto it = values_.find(name); it != values_.end()) return it->second;
  if (const Spec* s = findSpec(name); s && s->default_value) return s->default_value;
  return std::nullopt;
}

std::string ArgParser::get(const std::string& name) const {
  auto v = maybe(name);
  if (!v) throw UsageError("missing " + name + " (see '" + command_ + " --help')");
  return *v;
}

long long ArgParser::getInt(const std::string& name) const {
  const std::string v = get(name);
  std::size_t used = 0;
  long long out = 0;
  try {
    out = std::stoll(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != v.size() || v.empty()) throw UsageError(name + ": '" + v + "' is not a whole number");
  return out;
}

double ArgParser::getDouble(const std::string& name) const {
  const std::string v = get(name);
  std::size_t used = 0;
  double out = 0;
  try {
    out = std::stod(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != v.size() || v.empty() || !std::isfinite(out)) throw UsageError(name + ": '" + v + "' is not a finite number");
  return out;
}

std::vector<double> ArgParser::getDoubles(const std::string& name, std::size_t min_count, std::size_t max_count) const {
  const std::string v = get(name);
  std::vector<double> out;
  std::stringstream ss(v);
  std::string item;
  while (std::getline(ss, item, ',')) {
    std::size_t used = 0;
    double d = 0;
    try {
      d = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != item.size() || item.empty() || !std::isfinite(d))
      throw UsageError(name + ": '" + item + "' is not a finite number");
    out.push_back(d);
  }
  if (out.size() < min_count || out.size() > max_count)
    throw UsageError(name + ": expected " + std::to_string(min_count) +
                     (min_count == max_count ? "" : ".." + std::to_string(max_count)) + " comma-separated numbers, got '" + v + "'");
  return out;
}

namespace {
double nowSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

Progress::Progress(std::string label, std::size_t total)
    : label_(std::move(label)),
      total_(total),
      tty_(isatty(STDERR_FILENO) != 0),
      start_s_(nowSeconds()),
      uncaught_at_start_(std::uncaught_exceptions()) {
  draw();
}

Progress::~Progress() {
  if (finished_) return;
  if (std::uncaught_exceptions() > uncaught_at_start_) {
    // Unwinding from an error: say where the work stopped, never a 100 % it did not reach.
    finished_ = true;
    if (tty_) std::fputc('\n', stderr);
    std::fprintf(stderr, "%s: stopped at %zu/%zu\n", label_.c_str(), done_, total_);
    return;
  }
  finish();
}

void Progress::tick(std::size_t n) { set(done_ + n); }

void Progress::set(std::size_t done) {
  done_ = done > total_ ? total_ : done;
  draw();
}

void Progress::finish() {
  if (finished_) return;
  finished_ = true;
  done_ = total_;
  last_decile_ = -1;
  draw();
  if (tty_) std::fputc('\n', stderr);
}

void Progress::draw() {
  const double frac = total_ ? double(done_) / double(total_) : 1.0;
  const double elapsed = nowSeconds() - start_s_;
  if (tty_) {
    const int width = 30;
    const int filled = static_cast<int>(frac * width);
    std::fprintf(stderr, "\r%s [%s%s] %zu/%zu %5.1f%% %.1fs", label_.c_str(), std::string(filled, '#').c_str(),
                 std::string(width - filled, '.').c_str(), done_, total_, 100 * frac, elapsed);
    std::fflush(stderr);
  } else {
    const int decile = static_cast<int>(frac * 10);
    if (decile != last_decile_) {
      last_decile_ = decile;
      std::fprintf(stderr, "%s: %zu/%zu (%.0f%%) %.1fs\n", label_.c_str(), done_, total_, 100 * frac, elapsed);
    }
  }
}

std::optional<double> segmentKFlag(const ArgParser& p) {
  return p.has("--segment-k") ? std::optional<double>(p.getDouble("--segment-k")) : std::nullopt;
}

std::optional<int> segmentMinFlag(const ArgParser& p) {
  if (!p.has("--segment-min")) return std::nullopt;
  const long long v = p.getInt("--segment-min");
  if (v < 1 || v > 1'000'000) throw UsageError("--segment-min must be in [1, 1000000]");
  return static_cast<int>(v);
}

std::vector<std::string> takeRepeated(std::vector<std::string>& args, const std::string& name) {
  std::vector<std::string> values, rest;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == name && i + 1 < args.size()) {
      values.push_back(args[++i]);
    } else if (args[i].rfind(name + "=", 0) == 0) {
      values.push_back(args[i].substr(name.size() + 1));
    } else {
      rest.push_back(args[i]);
    }
  }
  if (!values.empty()) {
    rest.push_back(name);
    rest.push_back(values.back());
  }
  args = std::move(rest);
  return values;
}

std::vector<std::string> splitCommaList(const std::string& text) {
  std::vector<std::string> items;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    if (comma > start) items.push_back(text.substr(start, comma - start));
    start = comma + 1;
  }
  return items;
}

}  // namespace semmap::cli
