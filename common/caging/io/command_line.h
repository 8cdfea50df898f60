// The programs' "--name value" flags, parsed by CLI11 (Debian's libcli11-dev) from the flags each program declares
// with what they are for, which --help prints. An unknown flag or a flag without its value is an error that names
// it, never silently ignored; the typed getters refuse a value that is not what the flag takes, naming both.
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

// A flag a program takes: "--out" with a value named "DIR" in --help, or a switch ("--quiet": no value name); what
// it is for; whether it may be given more than once (GetAll).
struct Flag {
  std::string name;
  std::string value;
  std::string help;
  bool repeated = false;
};

class CommandLine {
 public:
  // `program` and `description` head --help. Throws UsageError.
  CommandLine(const std::string& program, const std::string& description, int argc, char** argv,
              const std::vector<Flag>& flags);

  // --help was given (every program takes it): help() is what to print, and nothing else was read.
  bool help_asked() const { return help_asked_; }
  const std::string& help() const { return help_; }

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
  std::map<std::string, std::string> values_;  // the value of each flag given ("" for a switch)
  std::map<std::string, std::vector<std::string>> all_values_;
  bool help_asked_ = false;
  std::string help_;
};

}  // namespace caging
