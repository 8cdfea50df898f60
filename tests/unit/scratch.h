// A scratch directory of this test process's own, removed when the process ends, so that no run of the unit
// tests leaves anything behind.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <string>
#include <system_error>

namespace caging::testing {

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
