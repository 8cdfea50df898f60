// The services' flags: a value that is not what the flag takes is refused with the flag and the value named.
#include "caging/io/command_line.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace caging {
namespace {

// A command line of `args` after the program's name, with --n and --count taking values.
CommandLine Parse(std::vector<std::string> args) {
  args.insert(args.begin(), "program");
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  return CommandLine(static_cast<int>(argv.size()), argv.data(), {"--n", "--count"}, {"--quiet"});
}

std::string RefusalOf(const std::vector<std::string>& args) {
  try {
    const CommandLine flags = Parse(args);
    flags.GetNumber("--n", 0);
    flags.GetUint("--count", 0);
  } catch (const UsageError& e) {
    return e.what();
  }
  return "";
}

TEST(CommandLine, NumbersAreReadWholeAndTheFallbackStandsForAFlagNotGiven) {
  EXPECT_EQ(Parse({"--n", "2"}).GetNumber("--n", 7), 2.0);
  EXPECT_EQ(Parse({"--n", "-0.25"}).GetNumber("--n", 7), -0.25);
  EXPECT_EQ(Parse({"--n", "1e-3"}).GetNumber("--n", 7), 1e-3);
  EXPECT_EQ(Parse({"--quiet"}).GetNumber("--n", 7), 7.0);
  EXPECT_EQ(Parse({"--count", "12"}).GetUint("--count", 3), 12u);
}

TEST(CommandLine, WhatIsNotANumberOrNotFiniteIsRefusedNamingTheFlagAndTheValue) {
  for (const std::string bad : {"abc", "2s", "", " 2", "nan", "inf", "-inf", "1e999", "0x"}) {
    EXPECT_EQ(RefusalOf({"--n", bad}), "--n must be a finite number, got '" + bad + "'") << bad;
  }
  EXPECT_EQ(RefusalOf({"--count", "-1"}), "--count must be a non-negative integer, got '-1'");
  EXPECT_EQ(RefusalOf({"--count", "2.5"}), "--count must be a non-negative integer, got '2.5'");
}

TEST(CommandLine, AnUnknownFlagOrAMissingValueIsRefused) {
  EXPECT_THROW(Parse({"--bogus"}), UsageError);
  EXPECT_THROW(Parse({"--n"}), UsageError);
}

}  // namespace
}  // namespace caging
