// What the integration tests share: the binaries and configs, scratch directories, processes started as a user
// starts them, and what a test may leave behind (processes on its domain, shared-memory files).
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "bus.h"
#include "test_files.h"

namespace caging::testing {

namespace fs = std::filesystem;

inline std::string Bin(const std::string& name) { return std::string(CAGING_BIN_DIR) + "/" + name; }

// A participant of the test's own on `domain`, with the project's profiles.
inline dds::BusOptions TestBusOptions(int domain) {
  dds::BusOptions options;
  options.domain = domain;
  options.profiles_file = dds::DefaultProfilesFile();
  return options;
}


// The paper scene with one piece of text replaced, written into dir.
inline fs::path EditedScene(const fs::path& dir, const std::string& find, const std::string& replace) {
  std::string text = ReadFile(ConfigPath("paper_scene.textproto"));
  const size_t at = text.find(find);
  EXPECT_NE(at, std::string::npos) << "the test's anchor text is gone from paper_scene.textproto: " << find;
  if (at != std::string::npos) text.replace(at, find.size(), replace);
  const fs::path path = dir / "scene.textproto";
  std::ofstream(path) << text;
  return path;
}

// A process started from the test, with its output in a file.
struct Process {
  pid_t pid = -1;
  fs::path output;
  Process() = default;
  // One owner per process: a copy destroyed would stop the process the other still waits for.
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;
  Process(Process&& other) noexcept : pid(std::exchange(other.pid, -1)), output(std::move(other.output)) {}
  Process& operator=(Process&&) = delete;
  int Wait() {
    int status = 0;
    waitpid(pid, &status, 0);
    pid = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }
  // Waits up to `timeout`; kills the process if it is still running then (and fails the test).
  int WaitFor(std::chrono::seconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      int status = 0;
      if (waitpid(pid, &status, WNOHANG) == pid) {
        pid = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    ADD_FAILURE() << "process " << pid << " still running after " << timeout.count() << " s";
    kill(pid, SIGKILL);
    return Wait();
  }
  // A process a test left running (it failed, or returned early) is asked to stop first: one killed outright
  // leaves its shared-memory files behind, and the next test would find them.
  ~Process() {
    if (pid <= 0) return;
    kill(pid, SIGTERM);
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    int status = 0;
    while (waitpid(pid, &status, WNOHANG) != pid) {
      if (std::chrono::steady_clock::now() > end) {
        kill(pid, SIGKILL);
        Wait();
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
};

inline Process Start(const std::vector<std::string>& args, const fs::path& output) {
  Process p;
  p.output = output;
  p.pid = fork();
  if (p.pid == 0) {
    const int fd = open(output.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, STDOUT_FILENO);
    dup2(fd, STDERR_FILENO);
    std::vector<char*> argv;
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  return p;
}

// Runs a process given bad input (args, output to `output`) and expects it refused: exit code 2, with `why` in
// what it wrote.
inline void ExpectRefused(const std::vector<std::string>& args, const fs::path& output, const std::string& why) {
  Process p = Start(args, output);
  EXPECT_EQ(p.WaitFor(std::chrono::seconds(10)), 2) << args[0];
  const std::string said = ReadFile(output);
  EXPECT_NE(said.find(why), std::string::npos) << "expected \"" << why << "\" in:\n" << said;
}

// Processes whose command line carries "--domain D": what a test on domain D may leave behind.
inline std::vector<pid_t> ProcessesOnDomain(int domain) {
  std::vector<pid_t> found;
  for (const auto& entry : fs::directory_iterator("/proc")) {
    const std::string name = entry.path().filename();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::string cmdline = ReadFile(entry.path() / "cmdline");
    std::replace(cmdline.begin(), cmdline.end(), '\0', ' ');
    if (cmdline.find("caging-") != std::string::npos &&
        cmdline.find("--domain " + std::to_string(domain) + " ") != std::string::npos) {
      found.push_back(std::stoi(name));
    }
  }
  return found;
}

inline std::set<std::string> SharedMemoryFiles() {
  std::set<std::string> files;
  for (const auto& entry : fs::directory_iterator("/dev/shm")) files.insert(entry.path().filename());
  return files;
}

// The shared-memory files there now that were not there at `before`: what a test left behind. (One that was there
// may be gone: a launcher that had a participant killed removes the files no live process maps, whoever left them.)
inline std::set<std::string> SharedMemoryFilesAddedSince(const std::set<std::string>& before) {
  std::set<std::string> added;
  for (const std::string& f : SharedMemoryFiles()) {
    if (!before.count(f)) added.insert(f);
  }
  return added;
}

inline std::string WithoutWallTime(const std::string& summary) {
  return std::regex_replace(summary, std::regex("\\n  \"wall_time_s\": [^\\n]*"), "");
}

// A number in a flat JSON object (a process's figures); NaN when it is not there.
inline double Figure(const std::string& json, const std::string& key) {
  std::smatch m;
  if (!std::regex_search(json, m, std::regex("\"" + key + "\": ([-0-9.e+]+)"))) return std::nan("");
  return std::stod(m[1].str());
}

}  // namespace caging::testing
