#include "replication/state_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>

namespace caging::replication {

namespace {

std::uint64_t Checksum(const unsigned char* bytes, size_t size) {
  std::uint64_t h = 1469598103934665603ULL;  // FNV-1a
  for (size_t k = 0; k < size; ++k) h = (h ^ bytes[k]) * 1099511628211ULL;
  return h;
}

}  // namespace

StateFile::StateFile(const std::string& path) : path_(path) {
  if (path.empty()) return;
  fd_ = open(path.c_str(), O_RDWR | O_CREAT, 0644);
  if (fd_ < 0) throw std::runtime_error(path + ": cannot open the state file");
}

StateFile::~StateFile() {
  if (fd_ >= 0) close(fd_);
}

std::optional<std::vector<double>> StateFile::Load(size_t count) const {
  if (fd_ < 0) return std::nullopt;
  const size_t payload = count * sizeof(double);
  std::vector<unsigned char> bytes(payload + sizeof(std::uint64_t));
  if (pread(fd_, bytes.data(), bytes.size(), 0) != static_cast<ssize_t>(bytes.size())) return std::nullopt;
  std::uint64_t stored = 0;
  std::memcpy(&stored, bytes.data() + payload, sizeof stored);
  if (stored != Checksum(bytes.data(), payload)) return std::nullopt;
  std::vector<double> values(count);
  std::memcpy(values.data(), bytes.data(), payload);
  for (double v : values) {
    if (!std::isfinite(v)) return std::nullopt;
  }
  return values;
}

void StateFile::Save(const std::vector<double>& values) {
  if (fd_ < 0) return;
  const size_t payload = values.size() * sizeof(double);
  buffer_.resize(payload + sizeof(std::uint64_t));
  std::memcpy(buffer_.data(), values.data(), payload);
  const std::uint64_t sum = Checksum(buffer_.data(), payload);
  std::memcpy(buffer_.data() + payload, &sum, sizeof sum);
  if (pwrite(fd_, buffer_.data(), buffer_.size(), 0) != static_cast<ssize_t>(buffer_.size())) {
    throw std::runtime_error(path_ + ": cannot write the state file");
  }
}

}  // namespace caging::replication
