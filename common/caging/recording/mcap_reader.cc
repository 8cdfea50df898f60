#include "caging/recording/mcap_reader.h"
#include "caging/recording/mcap_format.h"

#include <sys/stat.h>

#include <cerrno>
#include <cstring>

namespace caging {
namespace {

using namespace mcap;  // the opcodes and the magic (mcap_format.h)
constexpr std::uint64_t kRecordHeader = 1 + 8;  // opcode, content length

// A field that runs past the end of its record: the record is malformed.
struct Overrun {
  std::string field;
};

// Little-endian fields of one record's content.
class Cursor {
 public:
  Cursor(const char* data, std::uint64_t size) : p_(data), left_(size) {}
  std::uint64_t Uint(int bytes, const char* field) {
    Need(bytes, field);
    std::uint64_t v = 0;
    for (int i = 0; i < bytes; ++i) v |= std::uint64_t(static_cast<unsigned char>(p_[i])) << (8 * i);
    Skip(bytes);
    return v;
  }
  std::uint8_t U8(const char* field) { return static_cast<std::uint8_t>(Uint(1, field)); }
  std::uint16_t U16(const char* field) { return static_cast<std::uint16_t>(Uint(2, field)); }
  std::uint32_t U32(const char* field) { return static_cast<std::uint32_t>(Uint(4, field)); }
  std::uint64_t U64(const char* field) { return Uint(8, field); }
  std::string Bytes(std::uint64_t n, const char* field) {
    Need(n, field);
    std::string s(p_, n);
    Skip(n);
    return s;
  }
  // String and Bytes fields: a uint32 length, then the bytes.
  std::string Str(const char* field) { return Bytes(U32(field), field); }
  // Map and Array fields: a uint32 byte length, then the entries, read by the returned cursor.
  Cursor Prefixed(const char* field) {
    const std::uint32_t n = U32(field);
    Need(n, field);
    Cursor inner(p_, n);
    Skip(n);
    return inner;
  }
  std::string Rest() { return Bytes(left_, "data"); }
  const char* here() const { return p_; }
  std::uint64_t left() const { return left_; }

 private:
  void Need(std::uint64_t n, const char* field) const {
    if (n > left_) throw Overrun{field};
  }
  void Skip(std::uint64_t n) {
    p_ += n;
    left_ -= n;
  }
  const char* p_;
  std::uint64_t left_;
};

std::uint32_t Crc(const void* data, std::size_t size) { return Crc32Final(Crc32Update(Crc32Init(), data, size)); }

// Updates a CRC with a whole record as it is in the file: opcode, length (of all the content, even when only a
// part of it is covered), content.
std::uint32_t CrcOfRecord(std::uint32_t state, std::uint8_t opcode, const std::string& covered, std::uint64_t length) {
  char head[kRecordHeader];
  head[0] = static_cast<char>(opcode);
  for (int i = 0; i < 8; ++i) head[1 + i] = static_cast<char>((length >> (8 * i)) & 0xFF);
  state = Crc32Update(state, head, sizeof head);
  return Crc32Update(state, covered.data(), covered.size());
}

std::uint32_t CrcOfRecord(std::uint32_t state, std::uint8_t opcode, const std::string& content) {
  return CrcOfRecord(state, opcode, content, content.size());
}

std::string Hex32(std::uint32_t v) {
  char b[12];
  std::snprintf(b, sizeof b, "%08x", v);
  return b;
}

}  // namespace

McapReader::McapReader(const std::string& path) : path_(path) {
  file_ = std::fopen(path.c_str(), "rb");
  if (file_ == nullptr) throw McapError(path + ": cannot open the recording: " + std::strerror(errno));
  struct stat st {};
  if (fstat(fileno(file_), &st) != 0 || !S_ISREG(st.st_mode)) {
    std::fclose(file_);
    file_ = nullptr;
    throw McapError(path + ": not a regular file");
  }
  file_size_ = static_cast<std::uint64_t>(st.st_size);
  char magic[sizeof kMagic];
  if (std::fread(magic, 1, sizeof magic, file_) != sizeof magic || std::memcmp(magic, kMagic, sizeof magic) != 0) {
    std::fclose(file_);
    file_ = nullptr;
    throw McapError(path + ": not an MCAP file (it does not start with the MCAP magic)");
  }
  offset_ = sizeof kMagic;
  data_crc_ = Crc32Update(Crc32Init(), magic, sizeof magic);
  RawRecord header;
  if (!ReadRecord(&header) || header.opcode != kHeader) {
    std::fclose(file_);
    file_ = nullptr;
    throw McapError(path + ": not an MCAP file (no Header record after the magic)");
  }
  data_crc_ = CrcOfRecord(data_crc_, header.opcode, header.content);
  try {
    Cursor c(header.content.data(), header.content.size());
    profile_ = c.Str("profile");
    library_ = c.Str("library");
  } catch (const Overrun& o) {
    std::fclose(file_);
    file_ = nullptr;
    throw McapError(path + ": offset 8: the Header's " + o.field + " overruns the record");
  }
}

McapReader::~McapReader() {
  if (file_ != nullptr) std::fclose(file_);
}

void McapReader::Fail(std::uint64_t offset, const std::string& what) const {
  throw McapError(path_ + ": offset " + std::to_string(offset) + ": " + what);
}

bool McapReader::ReadRecord(RawRecord* record) {
  const std::uint64_t left = file_size_ > offset_ ? file_size_ - offset_ : 0;
  char head[kRecordHeader];
  const std::size_t got = left >= kRecordHeader ? std::fread(head, 1, sizeof head, file_) : 0;
  if (got < kRecordHeader) {
    torn_bytes_ = left;
    return false;
  }
  Cursor c(head, sizeof head);
  record->opcode = c.U8("opcode");
  const std::uint64_t length = c.U64("length");
  // A length beyond the end of the file is a record the writer did not finish: the torn end of a killed run.
  if (length > left - kRecordHeader) {
    torn_bytes_ = left;
    return false;
  }
  record->offset = offset_;
  record->content.resize(length);
  if (std::fread(record->content.data(), 1, length, file_) != length) {
    torn_bytes_ = left;  // the file shrank under us: what is left is not a whole record
    return false;
  }
  offset_ += kRecordHeader + length;
  return true;
}

bool McapReader::Next(Message* message) {
  while (!done_) {
    // The open chunk's records first.
    if (chunk_pos_ < chunk_.size()) {
      const std::uint64_t at = chunk_offset_;
      Cursor c(chunk_.data() + chunk_pos_, chunk_.size() - chunk_pos_);
      std::uint8_t opcode = 0;
      std::uint64_t length = 0;
      try {
        opcode = c.U8("opcode");
        length = c.U64("length");
      } catch (const Overrun&) {
        Fail(at, "a record inside the chunk overruns it");
      }
      if (length > c.left()) Fail(at, "a record inside the chunk overruns it");
      const std::string content(c.here(), length);
      chunk_pos_ += kRecordHeader + length;
      if (Handle(opcode, content, at, message)) return true;
      continue;
    }
    RawRecord record;
    if (!ReadRecord(&record)) {
      done_ = true;  // the end of what was written: no DataEnd, so no summary either
      break;
    }
    if (record.opcode == kDataEnd) {
      try {
        Cursor c(record.content.data(), record.content.size());
        const std::uint32_t crc = c.U32("data section CRC");
        if (crc != 0 && crc != Crc32Final(data_crc_)) {
          Fail(record.offset, "the data section's CRC is " + Hex32(Crc32Final(data_crc_)) + ", DataEnd says " +
                                  Hex32(crc));
        }
      } catch (const Overrun& o) {
        Fail(record.offset, "DataEnd's " + o.field + " overruns the record");
      }
      done_ = true;
      ReadToFooter();
      break;
    }
    data_crc_ = CrcOfRecord(data_crc_, record.opcode, record.content);  // every byte before DataEnd
    if (record.opcode == kChunk) {
      OpenChunk(record);
      continue;
    }
    if (record.opcode == kFooter) {  // a file without DataEnd: malformed, but its messages were all read
      done_ = true;
      break;
    }
    if (Handle(record.opcode, record.content, record.offset, message)) return true;
  }
  return false;
}

void McapReader::OpenChunk(const RawRecord& record) {
  try {
    Cursor c(record.content.data(), record.content.size());
    c.U64("message start time");
    c.U64("message end time");
    const std::uint64_t uncompressed_size = c.U64("uncompressed size");
    const std::uint32_t crc = c.U32("uncompressed CRC");
    const std::string compression = c.Str("compression");
    const std::uint64_t records_size = c.U64("records length");
    if (!compression.empty()) {
      Fail(record.offset, "the chunk is compressed with '" + compression + "', which this reader does not read");
    }
    if (records_size != c.left()) Fail(record.offset, "the chunk's records length differs from the record's");
    if (uncompressed_size != records_size) Fail(record.offset, "an uncompressed chunk whose sizes differ");
    chunk_ = c.Bytes(records_size, "records");
    if (crc != 0 && crc != Crc(chunk_.data(), chunk_.size())) {
      Fail(record.offset, "chunk CRC mismatch: the records give " + Hex32(Crc(chunk_.data(), chunk_.size())) +
                              ", the chunk says " + Hex32(crc));
    }
  } catch (const Overrun& o) {
    Fail(record.offset, "the chunk's " + o.field + " overruns the record");
  }
  chunk_pos_ = 0;
  chunk_offset_ = record.offset;
  ++chunks_read_;
}

bool McapReader::Handle(std::uint8_t opcode, const std::string& content, std::uint64_t offset, Message* message) {
  try {
    Cursor c(content.data(), content.size());
    switch (opcode) {
      case kSchema: {
        Schema s;
        s.id = c.U16("schema id");
        s.name = c.Str("schema name");
        s.encoding = c.Str("schema encoding");
        s.data = c.Str("schema data");
        if (s.id == 0) Fail(offset, "schema id 0 is reserved for 'no schema'");
        const auto it = schemas_.find(s.id);
        if (it != schemas_.end() &&
            (it->second.name != s.name || it->second.encoding != s.encoding || it->second.data != s.data)) {
          Fail(offset, "schema " + std::to_string(s.id) + " redefined differently");
        }
        schemas_[s.id] = std::move(s);
        return false;
      }
      case kChannel: {
        Channel ch;
        ch.id = c.U16("channel id");
        ch.schema_id = c.U16("channel schema id");
        ch.topic = c.Str("channel topic");
        ch.message_encoding = c.Str("channel message encoding");
        Cursor map = c.Prefixed("channel metadata");
        while (map.left() > 0) {
          std::string key = map.Str("metadata key");
          ch.metadata[key] = map.Str("metadata value");
        }
        if (ch.schema_id != 0 && !schemas_.count(ch.schema_id)) {
          Fail(offset, "channel " + ch.topic + " refers to schema " + std::to_string(ch.schema_id) +
                           ", which is not defined before it");
        }
        const auto it = channels_.find(ch.id);
        if (it != channels_.end() && (it->second.topic != ch.topic || it->second.schema_id != ch.schema_id ||
                                      it->second.message_encoding != ch.message_encoding)) {
          Fail(offset, "channel " + std::to_string(ch.id) + " redefined differently");
        }
        channels_[ch.id] = std::move(ch);
        return false;
      }
      case kMessage: {
        message->channel_id = c.U16("message channel id");
        message->sequence = c.U32("message sequence");
        message->log_time_ns = c.U64("message log time");
        message->publish_time_ns = c.U64("message publish time");
        message->data = c.Rest();
        if (!channels_.count(message->channel_id)) {
          Fail(offset, "a message on channel " + std::to_string(message->channel_id) +
                           ", which is not defined before it");
        }
        return true;
      }
      case kHeader:
        Fail(offset, "a second Header");
      default:
        return false;  // indexes, statistics, attachments, metadata, unknown opcodes: not needed to play it back
    }
  } catch (const Overrun& o) {
    Fail(offset, "the " + o.field + " field overruns its record");
  }
}

void McapReader::ReadToFooter() {
  // The summary's CRC covers everything from the end of DataEnd up to the Footer's own CRC field.
  std::uint32_t summary_crc = Crc32Init();
  RawRecord record;
  while (ReadRecord(&record)) {
    if (record.opcode != kFooter) {
      summary_crc = CrcOfRecord(summary_crc, record.opcode, record.content);
      continue;
    }
    summary_crc = CrcOfRecord(summary_crc, record.opcode, record.content.substr(0, 16), record.content.size());
    std::uint32_t crc = 0;
    try {
      Cursor c(record.content.data(), record.content.size());
      c.U64("summary start");
      c.U64("summary offset start");
      crc = c.U32("summary CRC");
    } catch (const Overrun& o) {
      Fail(record.offset, "the Footer's " + o.field + " overruns the record");
    }
    if (crc != 0 && crc != Crc32Final(summary_crc)) {
      Fail(record.offset, "the summary's CRC is " + Hex32(Crc32Final(summary_crc)) + ", the Footer says " + Hex32(crc));
    }
    char magic[sizeof kMagic];
    complete_ = std::fread(magic, 1, sizeof magic, file_) == sizeof magic &&
                std::memcmp(magic, kMagic, sizeof magic) == 0;
    if (!complete_) torn_bytes_ = file_size_ - offset_;
    return;
  }
}

}  // namespace caging
