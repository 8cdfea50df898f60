// What every kind of test reads: the project's configs (CAGING_CONFIG_DIR, set by the build) and whole files.
#pragma once

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace caging::testing {

inline std::string ConfigPath(const std::string& file) { return std::string(CAGING_CONFIG_DIR) + "/" + file; }

// A whole file as bytes (empty when it cannot be read).
inline std::string ReadFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace caging::testing
