// What the unit tests read and write: the project's configs, and a scratch directory of this test process's own,
// removed when the process ends, so that no run of the tests leaves anything behind.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace caging::testing {

inline std::string ConfigPath(const std::string& file) {
  return (std::filesystem::path(__FILE__).parent_path().parent_path().parent_path() / "config" / file).string();
}

inline std::string Slurp(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// `name` in the process's scratch directory (made on first use).
inline std::filesystem::path Scratch(const std::string& name) {
  struct Directory {
    std::filesystem::path path =
        std::filesystem::temp_directory_path() / ("caging_unit_" + std::to_string(getpid()));
    Directory() { std::filesystem::create_directories(path); }
    ~Directory() {
      std::error_code ignored;
      std::filesystem::remove_all(path, ignored);
    }
  };
  static const Directory directory;
  return directory.path / name;
}

}  // namespace caging::testing
