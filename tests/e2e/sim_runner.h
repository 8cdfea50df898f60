// Running caging-sim as a user does, from the tests: a fresh output directory, the exit code, what it printed,
// and the few summary.json fields the tests read.
#pragma once

#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <unistd.h>

#include "test_files.h"

namespace caging::testing {

struct SimRun {
  int exit_code = -1;
  std::string stderr_text;
  std::filesystem::path out_dir;
  std::string summary;  // summary.json, empty if not written
  std::string steps;    // steps.csv, empty if not written
};

// args are appended after the binary; "--out" is not added: pass it in args when wanted.
inline SimRun RunSim(const std::string& args, const std::filesystem::path& out_dir) {
  SimRun run;
  run.out_dir = out_dir;
  const std::filesystem::path err = out_dir.string() + ".stderr";
  std::filesystem::create_directories(err.parent_path());
  const std::string command = std::string(CAGING_SIM_BINARY) + " " + args + " 2> '" + err.string() + "' < /dev/null";
  const int status = std::system(command.c_str());
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  run.stderr_text = ReadFile(err);
  if (std::filesystem::exists(out_dir / "summary.json")) run.summary = ReadFile(out_dir / "summary.json");
  if (std::filesystem::exists(out_dir / "steps.csv")) run.steps = ReadFile(out_dir / "steps.csv");
  return run;
}

// The raw JSON text of a top-level field of summary.json ("true", "0.12", "{...}", "null").
inline std::string JsonField(const std::string& json, const std::string& key) {
  const std::regex re("\"" + key + "\": ([^\\n]*?),?\\n");
  std::smatch m;
  return std::regex_search(json, m, re) ? m[1].str() : std::string();
}

inline double JsonNumber(const std::string& json, const std::string& key) {
  const std::string v = JsonField(json, key);
  return v.empty() || v == "null" ? std::nan("") : std::stod(v);
}

}  // namespace caging::testing
