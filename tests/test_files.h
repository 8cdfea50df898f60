// What every kind of test uses: the project's configs (CAGING_CONFIG_DIR, set by the build), whole files, and
// scratch paths.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <system_error>

namespace caging::testing {

inline std::string ConfigPath(const std::string& file) { return std::string(CAGING_CONFIG_DIR) + "/" + file; }

// A whole file as bytes (empty when it cannot be read).
inline std::string ReadFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// A path of this test process's own, under one directory that goes when the process ends, so that no run of the
// tests leaves anything behind. Nothing is at the path (what an earlier use left is removed) and its parent
// exists: for a file, or for a directory the code under test must make itself.
inline std::filesystem::path ScratchPath(const std::string& name) {
  struct Directory {
    pid_t owner = getpid();
    std::filesystem::path path = std::filesystem::temp_directory_path() / ("caging_test_" + std::to_string(owner));
    ~Directory() {
      if (getpid() != owner) return;  // a forked child that did not exec
      std::error_code ignored;
      std::filesystem::remove_all(path, ignored);
    }
  };
  static const Directory directory;
  const std::filesystem::path path = directory.path / name;
  std::filesystem::remove_all(path);
  std::filesystem::create_directories(path.parent_path());
  return path;
}

// The same, made an empty directory.
inline std::filesystem::path ScratchDirectory(const std::string& name) {
  const std::filesystem::path path = ScratchPath(name);
  std::filesystem::create_directories(path);
  return path;
}

// The paper scene with its first robot starting at x = 1e154, written into `dir`: the phase error overflows in the
// first period, a numerical fault. Its path, or empty if the shipped scene no longer starts that robot where this
// expects (a test failure).
inline std::filesystem::path SceneThatOverflows(const std::filesystem::path& dir) {
  std::string scene = ReadFile(ConfigPath("paper_scene.textproto"));
  const std::string first_robot = "robot_start { x: 1.0 y: 16.5";
  const size_t at = scene.find(first_robot);
  if (at == std::string::npos) {
    ADD_FAILURE() << "paper_scene.textproto starts no robot at (1.0, 16.5)";
    return {};
  }
  scene.replace(at, first_robot.size(), "robot_start { x: 1e154 y: 16.5");
  const std::filesystem::path config = dir / "far.textproto";
  std::ofstream(config) << scene;
  return config;
}

}  // namespace caging::testing
