#include "caging/io/command_line.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>

namespace caging {

CommandLine::CommandLine(int argc, char** argv, const std::vector<std::string>& value_flags,
                         const std::vector<std::string>& switch_flags) {
  auto known = [](const std::vector<std::string>& list, const std::string& f) {
    return std::find(list.begin(), list.end(), f) != list.end();
  };
  for (int k = 1; k < argc; ++k) {
    const std::string arg = argv[k];
    if (known(switch_flags, arg)) {
      values_[arg] = "";
    } else if (known(value_flags, arg)) {
      if (k + 1 >= argc) throw UsageError(arg + " needs a value");
      values_[arg] = argv[++k];
      all_values_[arg].push_back(values_[arg]);
    } else {
      throw UsageError("unknown argument '" + arg + "'");
    }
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
