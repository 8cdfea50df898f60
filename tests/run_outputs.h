// What the tests compare of a run's outputs: the recording's messages and the summary but for its wall time.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <regex>
#include <string>
#include <vector>

#include "caging/recording/mcap_reader.h"

namespace caging::testing {

// Every message of a recording but /config's (which names the program that wrote it), as topic, log time and
// bytes, in order; a torn file is a test failure.
inline std::vector<std::string> RecordedMessages(const std::filesystem::path& path) {
  McapReader reader(path.string());
  std::vector<std::string> messages;
  McapReader::Message m;
  while (reader.Next(&m)) {
    const std::string& topic = reader.channel(m.channel_id).topic;
    if (topic != "/config") messages.push_back(topic + " " + std::to_string(m.log_time_ns) + " " + m.data);
  }
  EXPECT_TRUE(reader.complete()) << path;
  return messages;
}

// summary.json without its wall time, the one figure two runs of one mission differ in.
inline std::string WithoutWallTime(const std::string& summary) {
  return std::regex_replace(summary, std::regex("\\n  \"wall_time_s\": [^\\n]*"), "");
}

}  // namespace caging::testing
