// A writer of MCAP files (https://mcap.dev/spec, major version 0), the log format that Foxglove and rosbag2 read.
//
// Only what a recording needs: schemas, channels and messages, in uncompressed chunks, each followed by its message
// indexes; at the end DataEnd, a summary section (schemas, channels, statistics, chunk indexes), the summary offsets,
// the footer and the closing magic. Every CRC the format has is written: each chunk's, the data section's and the
// summary's.
//
// Crash safety: the file is written in place, never renamed at the end. Schema and channel records go to the data
// section as soon as they are added, and a chunk goes to the file (and is flushed to the kernel) as soon as it is
// full or spans `chunk_duration_ns` of log time. A process killed mid-run therefore leaves a valid MCAP prefix
// (magic, header, schemas, channels, complete chunks, perhaps one torn record at the end) that a streaming reader
// tolerant of a missing summary reads up to the last flushed chunk. Losing power is not covered (no fsync).
#pragma once

#include <cstdint>
#include <cstdio>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace caging {

class McapError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// CRC-32 as MCAP uses it (ISO-HDLC, the one of zlib and PNG): Crc32Final(Crc32Update(Crc32Init(), data, n)).
std::uint32_t Crc32Init();
std::uint32_t Crc32Update(std::uint32_t state, const void* data, std::size_t size);
std::uint32_t Crc32Final(std::uint32_t state);

class McapWriter {
 public:
  struct Options {
    std::string profile;                              // the Header's profile ("" for none)
    std::string library = "caging";                   // the Header's library
    std::size_t chunk_size_bytes = 1 << 20;           // a chunk is written once its records reach this size
    std::uint64_t chunk_duration_ns = 1000000000ULL;  // ... or once it spans this much log time
  };

  // Creates (or truncates) `path` and writes the magic and the header. Throws McapError naming the path.
  McapWriter(const std::string& path, Options options);
  // Closes the file properly if Close() was not called; errors are swallowed there (the file is then a prefix).
  ~McapWriter();
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  // Returns the schema id (from 1; 0 means "no schema" in MCAP). For protobuf: name is the full message name,
  // encoding "protobuf", data a serialized google.protobuf.FileDescriptorSet.
  std::uint16_t AddSchema(const std::string& name, const std::string& encoding, const std::string& data);
  // Returns the channel id (from 1).
  std::uint16_t AddChannel(std::uint16_t schema_id, const std::string& topic, const std::string& message_encoding,
                           const std::map<std::string, std::string>& metadata = {});
  // Appends a message to the open chunk; closes the chunk first if this message would make it span more than
  // chunk_duration_ns, and after if it is then full. Each channel numbers its messages 0, 1, 2, ...
  // Throws McapError on an unknown channel, on a write error, and after Close().
  void Write(std::uint16_t channel_id, std::uint64_t log_time_ns, std::uint64_t publish_time_ns,
             const std::string& data);
  // Writes the open chunk (if it holds a message) and its indexes, and flushes the file to the kernel.
  void Flush();
  // Flush, then DataEnd, the summary, the footer and the magic; closes the file. Idempotent.
  void Close();

  const std::string& path() const { return path_; }
  std::uint64_t bytes_written() const { return offset_; }
  std::uint64_t message_count() const { return message_count_; }
  std::uint32_t chunk_count() const { return static_cast<std::uint32_t>(chunk_indexes_.size()); }

 private:
  struct Channel {
    std::uint16_t schema_id;
    std::uint32_t next_sequence = 0;
    std::uint64_t message_count = 0;
  };

  void WriteToFile(const std::string& bytes, bool in_data_section);
  void WriteChunk();
  void RequireOpen() const;

  std::string path_;
  Options options_;
  std::FILE* file_ = nullptr;
  std::uint64_t offset_ = 0;
  std::uint32_t data_crc_ = 0;

  std::vector<std::string> schema_records_;   // as written, repeated in the summary
  std::vector<std::string> channel_records_;
  std::map<std::uint16_t, Channel> channels_;

  // The open chunk: its records, and per channel the (log time, offset in `chunk_`) of each message.
  std::string chunk_;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_index_;
  std::uint64_t chunk_start_ns_ = 0, chunk_end_ns_ = 0;
  bool chunk_has_messages_ = false;

  std::vector<std::string> chunk_indexes_;  // ChunkIndex records for the summary
  std::uint64_t message_count_ = 0;
  std::uint64_t first_time_ns_ = 0, last_time_ns_ = 0;
};

}  // namespace caging
