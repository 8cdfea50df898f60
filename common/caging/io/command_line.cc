#include "caging/io/command_line.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>

#include <CLI/CLI.hpp>

namespace caging {

CommandLine::CommandLine(const std::string& program, const std::string& description, int argc, char** argv,
                         const std::vector<Flag>& flags) {
  CLI::App app(description, program);
  app.allow_extras();  // refused below, in this program's words
  std::map<std::string, std::vector<std::string>> given;
  std::map<std::string, CLI::Option*> switches;
  for (const Flag& f : flags) {
    if (f.value.empty()) {
      switches[f.name] = app.add_flag(f.name, f.help);
      continue;
    }
    CLI::Option* option = app.add_option(f.name, given[f.name], f.help)->type_name(f.value)->expected(1);
    // A flag given twice that may not be: the last value (as a user re-running with one more flag means it).
    option->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    help_asked_ = true;
    help_ = app.help();
    return;
  } catch (const CLI::ArgumentMismatch& e) {
    const std::string what = e.what();  // "--rate: 1 required R missing"
    throw UsageError(what.substr(0, what.find(':')) + " needs a value");
  } catch (const CLI::ParseError& e) {
    throw UsageError(e.what());
  }
  if (!app.remaining().empty()) throw UsageError("unknown argument '" + app.remaining().front() + "'");
  help_ = app.help();
  for (const Flag& f : flags) {
    if (f.value.empty()) {
      if (switches[f.name]->count() > 0) values_[f.name] = "";
      continue;
    }
    const std::vector<std::string>& values = given[f.name];
    if (values.empty()) continue;
    values_[f.name] = values.back();
    all_values_[f.name] = values;
  }
}

std::string CommandLine::Get(const std::string& flag, const std::string& fallback) const {
  const auto it = values_.find(flag);
  return it == values_.end() ? fallback : it->second;
}

const std::vector<std::string>& CommandLine::GetAll(const std::string& flag) const {
  static const std::vector<std::string> kNone;
  const auto it = all_values_.find(flag);
  return it == all_values_.end() ? kNone : it->second;
}

std::string CommandLine::Required(const std::string& flag) const {
  const auto it = values_.find(flag);
  if (it == values_.end()) throw UsageError(flag + " is required");
  return it->second;
}

std::uint64_t CommandLine::GetUint(const std::string& flag, std::uint64_t fallback) const {
  const auto it = values_.find(flag);
  if (it == values_.end()) return fallback;
  const std::string& v = it->second;
  if (v.empty() || v.size() > 20 || !std::all_of(v.begin(), v.end(), [](unsigned char c) { return std::isdigit(c); })) {
    throw UsageError(flag + " must be a non-negative integer, got '" + v + "'");
  }
  try {
    return std::stoull(v);
  } catch (const std::exception&) {
    throw UsageError(flag + " is out of range: '" + v + "'");
  }
}

AgentKind CommandLine::GetAgent(const std::string& flag, AgentKind fallback) const {
  const auto it = values_.find(flag);
  if (it == values_.end()) return fallback;
  AgentKind kind = fallback;
  if (!ParseAgentName(it->second, &kind)) {
    throw UsageError(flag + " must be one of " + AgentNames() + ", got '" + it->second + "'");
  }
  return kind;
}

double CommandLine::GetNumber(const std::string& flag, double fallback) const {
  const auto it = values_.find(flag);
  if (it == values_.end()) return fallback;
  const std::string& v = it->second;
  char* end = nullptr;
  errno = 0;
  // strtod skips leading blanks, and reads "nan" and "inf": none of them is a number of this flag.
  const bool blank_first = v.empty() || std::isspace(static_cast<unsigned char>(v[0]));
  const double number = blank_first ? NAN : std::strtod(v.c_str(), &end);
  if (!std::isfinite(number) || errno == ERANGE || end != v.c_str() + v.size()) {
    throw UsageError(flag + " must be a finite number, got '" + v + "'");
  }
  return number;
}

}  // namespace caging
