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
  return CommandLine("program", "A test.", static_cast<int>(argv.size()), argv.data(),
                     {{"--n", "X", "a number"}, {"--count", "N", "a count"}, {"--quiet", "", "a switch"},
                      {"--fault", "SPEC", "given again and again", true}});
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

TEST(CommandLine, AnUnknownFlagOrAMissingValueIsRefusedNamingIt) {
  for (const auto& [args, named] : std::vector<std::pair<std::vector<std::string>, std::string>>{
           {{"--bogus"}, "unknown argument '--bogus'"}, {{"stray"}, "unknown argument 'stray'"}, {{"--n"}, "--n"}}) {
    try {
      Parse(args);
      ADD_FAILURE() << "accepted " << args[0];
    } catch (const UsageError& e) {
      EXPECT_NE(std::string(e.what()).find(named), std::string::npos) << e.what();
    }
  }
}

TEST(CommandLine, AFlagGivenAgainTakesItsLastValueAndARepeatedOneKeepsEvery) {
  const CommandLine flags = Parse({"--n", "1", "--n", "2", "--fault", "a", "--fault", "b", "--quiet"});
  EXPECT_EQ(flags.Get("--n", ""), "2");
  EXPECT_EQ(flags.GetAll("--fault"), (std::vector<std::string>{"a", "b"}));
  EXPECT_TRUE(flags.has("--quiet"));
  EXPECT_FALSE(flags.has("--count"));
  EXPECT_EQ(Parse({"--n=3"}).Get("--n", ""), "3");
}

TEST(CommandLine, HelpIsMadeFromTheDeclaredFlags) {
  const CommandLine flags = Parse({"--help", "--bogus"});
  ASSERT_TRUE(flags.help_asked());
  for (const char* shown : {"A test.", "--n X", "a number", "--count N", "--quiet", "a switch", "--help"}) {
    EXPECT_NE(flags.help().find(shown), std::string::npos) << shown << " in\n" << flags.help();
  }
  EXPECT_FALSE(Parse({"--quiet"}).help_asked());
}

}  // namespace
}  // namespace caging
