#include "caging/recording/mcap_writer.h"
#include "caging/recording/mcap_format.h"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>

namespace caging {
namespace {

using namespace mcap;  // the opcodes and the magic (mcap_format.h)

// Little-endian serialization of MCAP's field types into a byte string.
class Bytes {
 public:
  Bytes& U8(std::uint8_t v) { return Raw(&v, 1); }
  Bytes& U16(std::uint16_t v) { return Le(v, 2); }
  Bytes& U32(std::uint32_t v) { return Le(v, 4); }
  Bytes& U64(std::uint64_t v) { return Le(v, 8); }
  // String and Bytes fields: a uint32 length, then the bytes.
  Bytes& Str(const std::string& s) {
    U32(static_cast<std::uint32_t>(s.size()));
    return Raw(s.data(), s.size());
  }
  Bytes& Raw(const void* data, std::size_t size) {
    s_.append(static_cast<const char*>(data), size);
    return *this;
  }
  Bytes& Raw(const std::string& s) { return Raw(s.data(), s.size()); }
  const std::string& str() const { return s_; }
  std::size_t size() const { return s_.size(); }

 private:
  Bytes& Le(std::uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) s_.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
    return *this;
  }
  std::string s_;
};

// A record: opcode, uint64 content length, content.
std::string Record(Opcode opcode, const Bytes& content) {
  Bytes r;
  r.U8(opcode).U64(content.size()).Raw(content.str());
  return r.str();
}

// Map and Array fields: a uint32 byte length, then the entries.
Bytes Prefixed(const Bytes& entries) {
  Bytes b;
  b.U32(static_cast<std::uint32_t>(entries.size())).Raw(entries.str());
  return b;
}

const std::array<std::uint32_t, 256>& CrcTable() {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t n = 0; n < 256; ++n) {
      std::uint32_t c = n;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[n] = c;
    }
    return t;
  }();
  return table;
}

}  // namespace

std::uint32_t Crc32Init() { return 0xFFFFFFFFu; }

std::uint32_t Crc32Update(std::uint32_t state, const void* data, std::size_t size) {
  const auto& table = CrcTable();
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < size; ++i) state = table[(state ^ p[i]) & 0xFF] ^ (state >> 8);
  return state;
}

std::uint32_t Crc32Final(std::uint32_t state) { return state ^ 0xFFFFFFFFu; }

McapWriter::McapWriter(const std::string& path, Options options) : path_(path), options_(std::move(options)) {
  file_ = std::fopen(path.c_str(), "wb");
  if (file_ == nullptr) throw McapError(path + ": cannot create the recording: " + std::strerror(errno));
  data_crc_ = Crc32Init();
  Bytes header;
  header.Str(options_.profile).Str(options_.library);
  WriteToFile(std::string(kMagic, sizeof kMagic) + Record(kHeader, header), true);
  std::fflush(file_);
}

McapWriter::~McapWriter() {
  if (file_ == nullptr) return;
  try {
    Close();
  } catch (const McapError&) {
    // A destructor must not throw; what was flushed before stays a readable prefix.
    if (file_ != nullptr) std::fclose(file_);
  }
}

void McapWriter::RequireOpen() const {
  if (file_ == nullptr) throw McapError(path_ + ": the recording is closed");
}

void McapWriter::WriteToFile(const std::string& bytes, bool in_data_section) {
  if (std::fwrite(bytes.data(), 1, bytes.size(), file_) != bytes.size()) {
    throw McapError(path_ + ": cannot write the recording: " + std::strerror(errno));
  }
  offset_ += bytes.size();
  if (in_data_section) data_crc_ = Crc32Update(data_crc_, bytes.data(), bytes.size());
}

std::uint16_t McapWriter::AddSchema(const std::string& name, const std::string& encoding, const std::string& data) {
  RequireOpen();
  const auto id = static_cast<std::uint16_t>(schema_records_.size() + 1);
  Bytes content;
  content.U16(id).Str(name).Str(encoding).Str(data);
  schema_records_.push_back(Record(kSchema, content));
  WriteToFile(schema_records_.back(), true);
  return id;
}

std::uint16_t McapWriter::AddChannel(std::uint16_t schema_id, const std::string& topic,
                                     const std::string& message_encoding,
                                     const std::map<std::string, std::string>& metadata) {
  RequireOpen();
  if (schema_id > schema_records_.size()) {
    throw McapError(path_ + ": channel " + topic + ": no schema " + std::to_string(schema_id));
  }
  const auto id = static_cast<std::uint16_t>(channel_records_.size() + 1);
  Bytes entries;
  for (const auto& [key, value] : metadata) entries.Str(key).Str(value);
  Bytes content;
  content.U16(id).U16(schema_id).Str(topic).Str(message_encoding).Raw(Prefixed(entries).str());
  channel_records_.push_back(Record(kChannel, content));
  channels_[id] = Channel{schema_id};
  WriteToFile(channel_records_.back(), true);
  return id;
}

void McapWriter::Write(std::uint16_t channel_id, std::uint64_t log_time_ns, std::uint64_t publish_time_ns,
                       const std::string& data) {
  RequireOpen();
  const auto channel = channels_.find(channel_id);
  if (channel == channels_.end()) throw McapError(path_ + ": no channel " + std::to_string(channel_id));
  if (chunk_has_messages_ && log_time_ns >= chunk_start_ns_ + options_.chunk_duration_ns) WriteChunk();

  Bytes content;
  content.U16(channel_id).U32(channel->second.next_sequence++).U64(log_time_ns).U64(publish_time_ns).Raw(data);
  chunk_index_[channel_id].emplace_back(log_time_ns, chunk_.size());
  chunk_ += Record(kMessage, content);
  if (!chunk_has_messages_) {
    chunk_start_ns_ = chunk_end_ns_ = log_time_ns;
    chunk_has_messages_ = true;
  }
  chunk_start_ns_ = std::min(chunk_start_ns_, log_time_ns);
  chunk_end_ns_ = std::max(chunk_end_ns_, log_time_ns);
  if (message_count_ == 0) first_time_ns_ = last_time_ns_ = log_time_ns;
  first_time_ns_ = std::min(first_time_ns_, log_time_ns);
  last_time_ns_ = std::max(last_time_ns_, log_time_ns);
  ++message_count_;
  ++channel->second.message_count;

  if (chunk_.size() >= options_.chunk_size_bytes) WriteChunk();
}

// Chunk, then one MessageIndex per channel in it, then a flush: a reader of the prefix sees whole chunks.
void McapWriter::WriteChunk() {
  if (!chunk_has_messages_) return;
  const std::uint64_t chunk_start = offset_;
  Bytes content;
  content.U64(chunk_start_ns_).U64(chunk_end_ns_).U64(chunk_.size());
  content.U32(Crc32Final(Crc32Update(Crc32Init(), chunk_.data(), chunk_.size())));
  content.Str("");  // no compression
  content.U64(chunk_.size()).Raw(chunk_);
  WriteToFile(Record(kChunk, content), true);
  const std::uint64_t chunk_length = offset_ - chunk_start;

  Bytes index_offsets;
  const std::uint64_t indexes_start = offset_;
  for (const auto& [channel_id, entries] : chunk_index_) {
    Bytes tuples;
    for (const auto& [time, offset] : entries) tuples.U64(time).U64(offset);
    Bytes index;
    index.U16(channel_id).Raw(Prefixed(tuples).str());
    index_offsets.U16(channel_id).U64(offset_);
    WriteToFile(Record(kMessageIndex, index), true);
  }

  Bytes chunk_index;
  chunk_index.U64(chunk_start_ns_).U64(chunk_end_ns_).U64(chunk_start).U64(chunk_length);
  chunk_index.Raw(Prefixed(index_offsets).str()).U64(offset_ - indexes_start);
  chunk_index.Str("").U64(chunk_.size()).U64(chunk_.size());
  chunk_indexes_.push_back(Record(kChunkIndex, chunk_index));

  chunk_.clear();
  chunk_index_.clear();
  chunk_has_messages_ = false;
  if (std::fflush(file_) != 0) throw McapError(path_ + ": cannot write the recording: " + std::strerror(errno));
}

void McapWriter::Flush() {
  RequireOpen();
  WriteChunk();
  if (std::fflush(file_) != 0) throw McapError(path_ + ": cannot write the recording: " + std::strerror(errno));
}

void McapWriter::Close() {
  if (file_ == nullptr) return;
  WriteChunk();
  Bytes data_end;
  data_end.U32(Crc32Final(data_crc_));
  WriteToFile(Record(kDataEnd, data_end), false);

  // The summary: each group of records once, then where each group starts, for a reader that seeks.
  const std::uint64_t summary_start = offset_;
  std::uint32_t summary_crc = Crc32Init();
  auto summary_write = [&](const std::string& bytes) {
    WriteToFile(bytes, false);
    summary_crc = Crc32Update(summary_crc, bytes.data(), bytes.size());
  };
  struct Group {
    Opcode opcode;
    std::uint64_t start, length;
  };
  std::vector<Group> groups;
  auto write_group = [&](Opcode opcode, const std::vector<std::string>& records) {
    if (records.empty()) return;
    const std::uint64_t start = offset_;
    for (const std::string& r : records) summary_write(r);
    groups.push_back({opcode, start, offset_ - start});
  };
  write_group(kSchema, schema_records_);
  write_group(kChannel, channel_records_);

  Bytes counts;
  for (const auto& [id, channel] : channels_) counts.U16(id).U64(channel.message_count);
  Bytes statistics;
  statistics.U64(message_count_).U16(static_cast<std::uint16_t>(schema_records_.size()));
  statistics.U32(static_cast<std::uint32_t>(channel_records_.size())).U32(0).U32(0);  // no attachments, metadata
  statistics.U32(chunk_count()).U64(first_time_ns_).U64(last_time_ns_).Raw(Prefixed(counts).str());
  write_group(kStatistics, {Record(kStatistics, statistics)});
  write_group(kChunkIndex, chunk_indexes_);

  const std::uint64_t summary_offset_start = offset_;
  for (const Group& g : groups) {
    Bytes offset;
    offset.U8(g.opcode).U64(g.start).U64(g.length);
    summary_write(Record(kSummaryOffset, offset));
  }

  // The summary CRC covers the footer up to its own field.
  Bytes footer_prefix;
  footer_prefix.U8(kFooter).U64(8 + 8 + 4).U64(summary_start).U64(summary_offset_start);
  summary_crc = Crc32Update(summary_crc, footer_prefix.str().data(), footer_prefix.size());
  Bytes tail;
  tail.Raw(footer_prefix.str()).U32(Crc32Final(summary_crc)).Raw(kMagic, sizeof kMagic);
  WriteToFile(tail.str(), false);

  std::FILE* file = file_;
  file_ = nullptr;
  if (std::fclose(file) != 0) throw McapError(path_ + ": cannot write the recording: " + std::strerror(errno));
}

}  // namespace caging
