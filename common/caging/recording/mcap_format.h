// What the MCAP writer and reader share of the format (https://mcap.dev/spec, major version 0): the magic that
// opens and closes a file and the opcodes of the records they use.
#pragma once

#include <cstdint>

namespace caging::mcap {

enum Opcode : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kStatistics = 0x0B,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

inline constexpr char kMagic[] = {'\x89', 'M', 'C', 'A', 'P', '0', '\r', '\n'};

}  // namespace caging::mcap
