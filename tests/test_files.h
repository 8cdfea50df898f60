// What every kind of test uses: the project's configs (CAGING_CONFIG_DIR, set by the build), whole files, and
// scratch paths.
#pragma once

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

}  // namespace caging::testing
