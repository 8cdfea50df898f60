// A streaming reader of MCAP files (https://mcap.dev/spec, major version 0): the counterpart of McapWriter, for
// programs that play a recording back (caging-replay).
//
// It reads the file front to back, record by record, and hands out the messages in file order; it never seeks, so
// it needs neither the summary nor the footer. That is what makes it read the file of a writer that was killed
// (McapWriter's crash safety): the messages of every whole chunk up to the torn end, which it reports as
// torn_bytes(). Chunks must be uncompressed (McapWriter writes no other kind); a compressed one is an error naming
// its compression.
//
// What it checks as it goes: the leading magic and the Header, each chunk's CRC, the data section's CRC at
// DataEnd, the summary's CRC at the Footer, that every record fits in its chunk, that a channel's schema and a
// message's channel were defined before, and that a schema or channel id is never redefined differently. Every
// failure is an McapError naming the file and the byte offset. Records it has no use for (message and chunk
// indexes, attachments, metadata, statistics, unknown opcodes) are skipped, as the specification asks.
#pragma once

#include <cstdint>
#include <cstdio>
#include <map>
#include <string>

#include "caging/recording/mcap_writer.h"  // McapError

namespace caging {

class McapReader {
 public:
  struct Schema {
    std::uint16_t id = 0;
    std::string name, encoding, data;
  };
  struct Channel {
    std::uint16_t id = 0;
    std::uint16_t schema_id = 0;  // 0: no schema
    std::string topic, message_encoding;
    std::map<std::string, std::string> metadata;
  };
  struct Message {
    std::uint16_t channel_id = 0;
    std::uint32_t sequence = 0;
    std::uint64_t log_time_ns = 0, publish_time_ns = 0;
    std::string data;
  };

  // Opens `path` and reads the magic and the Header. Throws McapError naming the path: it cannot be opened, or it
  // is not an MCAP file.
  explicit McapReader(const std::string& path);
  ~McapReader();
  McapReader(const McapReader&) = delete;
  McapReader& operator=(const McapReader&) = delete;

  // The next message in file order into *message; false once the data section is over (DataEnd, or the end of
  // what was written). Reading on after false keeps returning false. Throws McapError on a corrupt file.
  bool Next(Message* message);

  // The schemas and channels read so far (the specification puts each before the first message that uses it).
  const std::map<std::uint16_t, Schema>& schemas() const { return schemas_; }
  const std::map<std::uint16_t, Channel>& channels() const { return channels_; }
  // The channel of a message Next() returned.
  const Channel& channel(std::uint16_t id) const { return channels_.at(id); }

  const std::string& path() const { return path_; }
  const std::string& profile() const { return profile_; }
  const std::string& library() const { return library_; }

  // Known once Next() has returned false:
  // DataEnd, the summary section, the Footer and the closing magic were all there (a file closed properly).
  bool complete() const { return complete_; }
  // Bytes at the end that make no whole record: a killed writer's last, partial write. 0 for a whole file.
  std::uint64_t torn_bytes() const { return torn_bytes_; }
  std::uint32_t chunks_read() const { return chunks_read_; }

 private:
  struct RawRecord {
    std::uint8_t opcode = 0;
    std::uint64_t offset = 0;  // of its opcode in the file
    std::string content;
  };

  // The next top-level record; false at the end of the file or at a torn end (counted in torn_bytes_).
  bool ReadRecord(RawRecord* record);
  // Handles one record of the data section, top-level or inside a chunk; true if it was a message (into *message).
  bool Handle(std::uint8_t opcode, const std::string& content, std::uint64_t offset, Message* message);
  void OpenChunk(const RawRecord& record);
  // After DataEnd: the summary up to the Footer and the closing magic, checking the summary's CRC.
  void ReadToFooter();
  [[noreturn]] void Fail(std::uint64_t offset, const std::string& what) const;

  std::string path_;
  std::FILE* file_ = nullptr;
  std::uint64_t file_size_ = 0;
  std::uint64_t offset_ = 0;    // of the next top-level record
  std::uint32_t data_crc_ = 0;  // of every byte before DataEnd
  std::string profile_, library_;
  std::map<std::uint16_t, Schema> schemas_;
  std::map<std::uint16_t, Channel> channels_;

  // The chunk being read: its records, where the next one starts, and the chunk's offset in the file.
  std::string chunk_;
  std::size_t chunk_pos_ = 0;
  std::uint64_t chunk_offset_ = 0;

  bool done_ = false, complete_ = false;
  std::uint64_t torn_bytes_ = 0;
  std::uint32_t chunks_read_ = 0;
};

}  // namespace caging
