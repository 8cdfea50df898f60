// What survives a participant's process: the physical state it simulates (a robot's pose and twist, the object,
// the mission's clock), kept in a small file written every period (saved_state.h says what is in it), so that a
// restarted process resumes where the hardware is rather than where the scene started it. Plain POSIX files: no
// transport.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

namespace caging::replication {

// A write is one pwrite() of a few dozen bytes with a checksum: a process killed at any moment leaves either the
// previous or the new state, never half of one.
class StateFile {
 public:
  // An empty path keeps nothing (Load() finds nothing, Save() does nothing).
  explicit StateFile(const std::string& path);
  ~StateFile();
  StateFile(const StateFile&) = delete;
  StateFile& operator=(const StateFile&) = delete;
  // The values last saved, if the file holds exactly `count` of them intact.
  std::optional<std::vector<double>> Load(size_t count) const;
  void Save(const std::vector<double>& values);

 private:
  std::string path_;
  int fd_ = -1;
  std::vector<unsigned char> buffer_;
};

}  // namespace caging::replication
