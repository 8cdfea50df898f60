// A small MCAP reader for the tests, written from the specification apart from the writer: it splits a file into
// records, opens the chunks, and cross-checks every index, count and CRC the file carries. A file cut short (a
// killed writer) is read up to its last whole record; its messages are those of the whole chunks.
#pragma once

#include <cstdint>
#include <fstream>
#include <iterator>
#include <map>
#include <string>
#include <vector>

#include <sys/wait.h>
#include <unistd.h>

#include "caging/recording/mcap_writer.h"

namespace caging::testing {

struct McapMessage {
  std::uint16_t channel = 0;
  std::uint32_t sequence = 0;
  std::uint64_t log_time = 0, publish_time = 0;
  std::string data;
};

struct McapSchema {
  std::string name, encoding, data;
};

struct McapChannel {
  std::uint16_t schema_id = 0;
  std::string topic, message_encoding;
  std::map<std::string, std::string> metadata;
};

struct McapContents {
  std::string profile, library;
  std::map<std::uint16_t, McapSchema> schemas;
  std::map<std::uint16_t, McapChannel> channels;
  std::vector<McapMessage> messages;   // in file order, from the whole chunks
  std::vector<std::uint8_t> opcodes;   // of the top-level records, in file order (magic excluded)
  int chunks = 0;
  bool complete = false;               // DataEnd, summary, footer and closing magic present
  // From the summary section, when complete.
  std::uint64_t statistics_messages = 0;
  std::uint32_t statistics_chunks = 0;
  std::uint64_t statistics_start = 0, statistics_end = 0;
  std::map<std::uint16_t, std::uint64_t> statistics_per_channel;
  int chunk_indexes = 0;
  std::vector<std::string> problems;   // every inconsistency found; empty for a good file (or a good prefix)

  std::size_t CountOn(const std::string& topic) const {
    std::size_t n = 0;
    for (const McapMessage& m : messages) n += channels.count(m.channel) && channels.at(m.channel).topic == topic;
    return n;
  }
  std::vector<const McapMessage*> On(const std::string& topic) const {
    std::vector<const McapMessage*> out;
    for (const McapMessage& m : messages) {
      if (channels.count(m.channel) && channels.at(m.channel).topic == topic) out.push_back(&m);
    }
    return out;
  }
};

namespace mcap_detail {

// Reads little-endian fields from [pos, end) of a byte string; any read past the end clears ok.
class Cursor {
 public:
  Cursor(const std::string& bytes, std::uint64_t pos, std::uint64_t end) : b_(bytes), pos_(pos), end_(end) {}
  std::uint64_t Uint(int size) {
    if (!Has(size)) return 0;
    std::uint64_t v = 0;
    for (int i = 0; i < size; ++i) v |= std::uint64_t(static_cast<unsigned char>(b_[pos_ + i])) << (8 * i);
    pos_ += size;
    return v;
  }
  std::uint8_t U8() { return static_cast<std::uint8_t>(Uint(1)); }
  std::uint16_t U16() { return static_cast<std::uint16_t>(Uint(2)); }
  std::uint32_t U32() { return static_cast<std::uint32_t>(Uint(4)); }
  std::uint64_t U64() { return Uint(8); }
  std::string Take(std::uint64_t n) {
    if (!Has(n)) return {};
    std::string s = b_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  std::string Str() { return Take(U32()); }
  // A Map or Array field: a uint32 byte length, then the entries, read by the returned cursor.
  Cursor Prefixed() {
    const std::uint32_t n = U32();
    const std::uint64_t start = pos_;
    if (Has(n)) pos_ += n;
    return Cursor(b_, start, ok_ ? start + n : start);
  }
  std::uint64_t pos() const { return pos_; }
  std::uint64_t end() const { return end_; }
  bool at_end() const { return pos_ == end_; }
  bool ok() const { return ok_; }

 private:
  bool Has(std::uint64_t n) {
    if (end_ - pos_ < n || pos_ > end_) ok_ = false;
    return ok_;
  }
  const std::string& b_;
  std::uint64_t pos_, end_;
  bool ok_ = true;
};

struct Rec {
  std::uint8_t opcode;
  std::uint64_t offset, length;  // of the whole record (opcode and length field included)
  std::uint64_t content;         // where its content starts
};

// The records of [begin, end), up to the first one that does not fit whole.
inline std::vector<Rec> Split(const std::string& bytes, std::uint64_t begin, std::uint64_t end) {
  std::vector<Rec> out;
  std::uint64_t pos = begin;
  while (end - pos >= 9) {
    Cursor c(bytes, pos, end);
    const std::uint8_t op = c.U8();
    const std::uint64_t len = c.U64();
    if (len > end - pos - 9) break;
    out.push_back({op, pos, 9 + len, pos + 9});
    pos += 9 + len;
  }
  return out;
}

inline std::uint32_t Crc(const std::string& bytes, std::uint64_t begin, std::uint64_t end) {
  return Crc32Final(Crc32Update(Crc32Init(), bytes.data() + begin, end - begin));
}

}  // namespace mcap_detail

inline const std::string& McapMagic() {
  static const std::string magic("\x89MCAP0\r\n", 8);
  return magic;
}

inline McapContents ReadMcap(const std::string& bytes) {
  using namespace mcap_detail;
  McapContents out;
  auto problem = [&](const std::string& p) { out.problems.push_back(p); };
  if (bytes.compare(0, 8, McapMagic()) != 0) {
    problem("no leading magic");
    return out;
  }
  // A complete file ends in footer + magic; then the records stop at the footer.
  const bool closing_magic = bytes.size() >= 16 + 29 && bytes.compare(bytes.size() - 8, 8, McapMagic()) == 0;
  const std::uint64_t records_end = closing_magic ? bytes.size() - 8 : bytes.size();
  const std::vector<Rec> records = Split(bytes, 8, records_end);
  if (records.empty() || records[0].opcode != 0x01) {
    problem("the first record is not a Header");
    return out;
  }
  std::uint64_t data_end_offset = 0;
  bool in_data = true;
  std::map<std::uint64_t, const Rec*> by_offset;
  for (const Rec& r : records) by_offset[r.offset] = &r;

  for (std::size_t k = 0; k < records.size(); ++k) {
    const Rec& r = records[k];
    out.opcodes.push_back(r.opcode);
    Cursor c(bytes, r.content, r.offset + r.length);
    switch (r.opcode) {
      case 0x01:
        out.profile = c.Str();
        out.library = c.Str();
        break;
      case 0x03: {
        const std::uint16_t id = c.U16();
        McapSchema s{c.Str(), c.Str(), c.Str()};
        if (in_data) out.schemas[id] = s;
        else if (!out.schemas.count(id) || out.schemas[id].data != s.data) problem("summary schema differs");
        break;
      }
      case 0x04: {
        const std::uint16_t id = c.U16();
        McapChannel ch;
        ch.schema_id = c.U16();
        ch.topic = c.Str();
        ch.message_encoding = c.Str();
        Cursor map = c.Prefixed();
        while (map.ok() && !map.at_end()) {
          const std::string key = map.Str();
          ch.metadata[key] = map.Str();
        }
        if (in_data) out.channels[id] = ch;
        else if (!out.channels.count(id) || out.channels[id].topic != ch.topic) problem("summary channel differs");
        if (ch.schema_id != 0 && !out.schemas.count(ch.schema_id)) problem("channel " + ch.topic + " before schema");
        break;
      }
      case 0x06: {
        ++out.chunks;
        const std::uint64_t start = c.U64(), end_time = c.U64(), size = c.U64();
        const std::uint32_t crc = c.U32();
        const std::string compression = c.Str();
        const std::uint64_t records_size = c.U64();
        const std::uint64_t inner = c.pos();
        if (!compression.empty()) problem("compressed chunk");
        if (records_size != size || inner + records_size != r.offset + r.length) problem("chunk sizes");
        if (crc != 0 && crc != Crc(bytes, inner, inner + records_size)) problem("chunk CRC");
        std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> seen;  // channel -> (time, off)
        for (const Rec& m : Split(bytes, inner, inner + records_size)) {
          if (m.opcode != 0x05) continue;
          Cursor mc(bytes, m.content, m.offset + m.length);
          McapMessage msg;
          msg.channel = mc.U16();
          msg.sequence = mc.U32();
          msg.log_time = mc.U64();
          msg.publish_time = mc.U64();
          msg.data = mc.Take(m.offset + m.length - mc.pos());
          if (!out.channels.count(msg.channel)) problem("message on an unknown channel");
          if (msg.log_time < start || msg.log_time > end_time) problem("message outside its chunk's times");
          seen[msg.channel].push_back({msg.log_time, m.offset - inner});
          out.messages.push_back(std::move(msg));
        }
        // The message indexes that follow must list exactly these messages.
        std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> indexed;
        std::size_t j = k + 1;
        for (; j < records.size() && records[j].opcode == 0x07; ++j) {
          Cursor ic(bytes, records[j].content, records[j].offset + records[j].length);
          const std::uint16_t channel = ic.U16();
          Cursor tuples = ic.Prefixed();
          while (tuples.ok() && !tuples.at_end()) {
            const std::uint64_t t = tuples.U64();
            indexed[channel].push_back({t, tuples.U64()});
          }
        }
        if (j == k + 1 && j == records.size()) break;  // a prefix cut right after the chunk: its indexes are lost
        if (indexed != seen) problem("message indexes differ from the chunk's messages");
        break;
      }
      case 0x0F: {
        data_end_offset = r.offset;
        in_data = false;
        const std::uint32_t crc = c.U32();
        if (crc != 0 && crc != Crc(bytes, 0, r.offset)) problem("data section CRC");
        break;
      }
      case 0x0B:
        out.statistics_messages = c.U64();
        c.U16();
        c.U32();
        c.U32();
        c.U32();
        out.statistics_chunks = c.U32();
        out.statistics_start = c.U64();
        out.statistics_end = c.U64();
        {
          Cursor map = c.Prefixed();
          while (map.ok() && !map.at_end()) {
            const std::uint16_t id = map.U16();
            out.statistics_per_channel[id] = map.U64();
          }
        }
        break;
      case 0x08: {
        ++out.chunk_indexes;
        c.U64();
        c.U64();
        const std::uint64_t chunk_offset = c.U64(), chunk_length = c.U64();
        if (!by_offset.count(chunk_offset) || by_offset[chunk_offset]->opcode != 0x06 ||
            by_offset[chunk_offset]->length != chunk_length) {
          problem("chunk index points at no chunk");
        }
        Cursor map = c.Prefixed();
        while (map.ok() && !map.at_end()) {
          map.U16();
          const std::uint64_t at = map.U64();
          if (!by_offset.count(at) || by_offset[at]->opcode != 0x07) problem("message index offset");
        }
        break;
      }
      case 0x0E: {
        const std::uint8_t group = c.U8();
        const std::uint64_t start = c.U64(), length = c.U64();
        for (const Rec& g : Split(bytes, start, start + length)) {
          if (g.opcode != group) problem("summary offset group holds another record");
        }
        break;
      }
      case 0x02: {
        const std::uint64_t summary_start = c.U64(), summary_offset_start = c.U64();
        const std::uint32_t crc = c.U32();
        if (summary_start != data_end_offset + 13) problem("footer: summary start");
        if (!by_offset.count(summary_offset_start) || by_offset[summary_offset_start]->opcode != 0x0E) {
          problem("footer: summary offset start");
        }
        if (crc != 0 && crc != Crc(bytes, summary_start, r.offset + 1 + 8 + 8 + 8)) problem("summary CRC");
        out.complete = closing_magic && k + 1 == records.size() && data_end_offset != 0;
        break;
      }
      default:
        break;
    }
    if (!c.ok()) problem("record at " + std::to_string(r.offset) + " overruns its length");
  }
  return out;
}

// A writer that dies mid-file: a child process writes 100 small messages in 100-byte chunks and exits without
// closing (no destructor, no Close, as if killed). True when the child exited so.
inline bool WriteAsAKilledWriter(const std::string& path) {
  const pid_t child = fork();
  if (child < 0) return false;
  if (child == 0) {
    McapWriter::Options options;
    options.chunk_size_bytes = 100;
    McapWriter writer(path, options);
    const std::uint16_t ch = writer.AddChannel(writer.AddSchema("x", "protobuf", ""), "/x", "protobuf");
    for (int i = 0; i < 100; ++i) writer.Write(ch, i, i, "0123456789");
    _exit(0);
  }
  int status = 0;
  waitpid(child, &status, 0);
  return WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

// The bytes of a whole, closed file of ten messages whose chunk is damaged: one payload byte changed (the chunk's
// CRC no longer matches).
inline std::string WriteWithACorruptedChunk(const std::string& path) {
  {
    McapWriter writer(path, {});
    const std::uint16_t ch = writer.AddChannel(writer.AddSchema("x", "protobuf", ""), "/x", "protobuf");
    for (int i = 0; i < 10; ++i) writer.Write(ch, i, i, "payload-" + std::to_string(i));
  }
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t at = bytes.find("payload-5");
  if (at != std::string::npos) bytes[at] = 'P';
  return bytes;
}

}  // namespace caging::testing
