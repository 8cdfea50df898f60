// A small parser for the services' "--name value" flags: unknown flags and missing values are errors that name
// the flag, never silently ignored.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "caging/decision/agents.h"

namespace caging {

class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class CommandLine {
 public:
  // value_flags take a value ("--out DIR"); switch_flags do not ("--quiet"). Throws UsageError.
  CommandLine(int argc, char** argv, const std::vector<std::string>& value_flags,
              const std::vector<std::string>& switch_flags);

  bool has(const std::string& flag) const { return values_.count(flag) > 0; }
  std::string Get(const std::string& flag, const std::string& fallback) const;
  std::string Required(const std::string& flag) const;
  // An unsigned integer; throws UsageError naming the flag if it is not one.
  std::uint64_t GetUint(const std::string& flag, std::uint64_t fallback) const;
  // A finite number ("2", "0.5", "1e-3"); throws UsageError naming the flag if it is not one.
  double GetNumber(const std::string& flag, double fallback) const;
  // An agent's name (agents.h: dtmc, fsm, dtmc-recovering); throws UsageError naming the flag if it is not one.
  AgentKind GetAgent(const std::string& flag, AgentKind fallback) const;
  // Every value of a flag that may be given more than once ("--fault A --fault B"), in order.
  const std::vector<std::string>& GetAll(const std::string& flag) const;

 private:
  std::map<std::string, std::string> values_;  // the last value of each flag
  std::map<std::string, std::vector<std::string>> all_values_;
};

}  // namespace caging
