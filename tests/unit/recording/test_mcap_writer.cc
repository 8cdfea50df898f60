// The MCAP writer against the specification, read back by the tests' own reader (mcap_test_reader.h), and a run's
// recording decoded with nothing but the schemas stored in it.
#include <google/protobuf/descriptor.pb.h>
#include <google/protobuf/dynamic_message.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "caging/io/config.h"
#include "caging/mission/mission.h"
#include "caging/recording/run_recording.h"
#include "mcap_test_reader.h"
#include "test_files.h"

namespace caging::testing {
namespace {

constexpr std::uint64_t kSecond = 1000000000ULL;

TEST(Crc32, MatchesTheCheckValueOfTheStandard) {
  const std::string nine = "123456789";
  EXPECT_EQ(Crc32Final(Crc32Update(Crc32Init(), nine.data(), nine.size())), 0xCBF43926u);
  // Updating in pieces is the same as at once.
  std::uint32_t state = Crc32Update(Crc32Init(), nine.data(), 4);
  EXPECT_EQ(Crc32Final(Crc32Update(state, nine.data() + 4, 5)), 0xCBF43926u);
}

TEST(McapWriter, AnEmptyFileIsMagicHeaderDataEndSummaryFooterMagic) {
  const auto path = ScratchPath("empty.mcap");
  {
    McapWriter writer(path.string(), {"", "test-lib"});
    writer.Close();
  }
  const std::string bytes = ReadFile(path);
  ASSERT_GE(bytes.size(), 16u);
  EXPECT_EQ(bytes.substr(0, 8), McapMagic());
  EXPECT_EQ(bytes.substr(bytes.size() - 8), McapMagic());
  const McapContents c = ReadMcap(bytes);
  EXPECT_TRUE(c.problems.empty()) << c.problems.front();
  EXPECT_TRUE(c.complete);
  EXPECT_EQ(c.library, "test-lib");
  // Header, DataEnd, Statistics, its SummaryOffset, Footer.
  EXPECT_EQ(c.opcodes, (std::vector<std::uint8_t>{0x01, 0x0F, 0x0B, 0x0E, 0x02}));
  EXPECT_EQ(c.statistics_messages, 0u);
  EXPECT_EQ(c.chunks, 0);
}

TEST(McapWriter, MessagesComeBackInChunksWithIndexesCountsAndCrcs) {
  const auto path = ScratchPath("two_channels.mcap");
  McapWriter::Options options;
  options.chunk_size_bytes = 200;  // a chunk every few messages
  {
    McapWriter writer(path.string(), options);
    const std::uint16_t s = writer.AddSchema("test.A", "protobuf", std::string("\x0a\x00", 2));
    const std::uint16_t a = writer.AddChannel(s, "/a", "protobuf", {{"k", "v"}});
    const std::uint16_t b = writer.AddChannel(s, "/b", "protobuf");
    for (int i = 0; i < 50; ++i) {
      writer.Write(a, 1000 + i, 1000 + i, "a" + std::to_string(i));
      if (i % 2 == 0) writer.Write(b, 1000 + i, 2000 + i, std::string(i, 'b'));
    }
    EXPECT_EQ(writer.message_count(), 75u);
    writer.Close();
  }
  const McapContents c = ReadMcap(ReadFile(path));
  for (const std::string& p : c.problems) ADD_FAILURE() << p;
  ASSERT_TRUE(c.complete);
  ASSERT_EQ(c.schemas.size(), 1u);
  EXPECT_EQ(c.schemas.begin()->first, 1);  // 0 means "no schema"
  EXPECT_EQ(c.schemas.begin()->second.name, "test.A");
  ASSERT_EQ(c.channels.size(), 2u);
  EXPECT_EQ(c.channels.at(1).metadata.at("k"), "v");
  EXPECT_EQ(c.CountOn("/a"), 50u);
  EXPECT_EQ(c.CountOn("/b"), 25u);
  EXPECT_GT(c.chunks, 5);
  EXPECT_EQ(c.chunk_indexes, c.chunks);
  EXPECT_EQ(c.statistics_chunks, static_cast<std::uint32_t>(c.chunks));
  EXPECT_EQ(c.statistics_messages, 75u);
  EXPECT_EQ(c.statistics_per_channel.at(1), 50u);
  EXPECT_EQ(c.statistics_per_channel.at(2), 25u);
  EXPECT_EQ(c.statistics_start, 1000u);
  EXPECT_EQ(c.statistics_end, 1049u);
  // Each channel numbers its own messages; payload and times as written.
  const auto b = c.On("/b");
  for (std::size_t i = 0; i < b.size(); ++i) {
    EXPECT_EQ(b[i]->sequence, i);
    EXPECT_EQ(b[i]->data, std::string(2 * i, 'b'));
    EXPECT_EQ(b[i]->log_time, 1000 + 2 * i);
    EXPECT_EQ(b[i]->publish_time, 2000 + 2 * i);
  }
}

TEST(McapWriter, ReaderNoticesACorruptedChunk) {
  // The reader above is only worth its checks if it fails on a bad file.
  const auto path = ScratchPath("corrupt.mcap");
  const std::string bytes = WriteWithACorruptedChunk(path.string());
  ASSERT_EQ(bytes.find("payload-5"), std::string::npos) << "the damage was not done";
  const McapContents c = ReadMcap(bytes);
  ASSERT_FALSE(c.problems.empty());
  EXPECT_EQ(c.problems.front(), "chunk CRC");
}

TEST(McapWriter, AChunkGoesToDiskOncePerSecondOfLogTime) {
  const auto path = ScratchPath("per_second.mcap");
  McapWriter writer(path.string(), {});  // 1 MiB chunks: only the time rule closes them here
  const std::uint16_t ch = writer.AddChannel(writer.AddSchema("x", "protobuf", ""), "/x", "protobuf");
  for (int i = 0; i < 10; ++i) writer.Write(ch, i * kSecond / 10, i * kSecond / 10, "m");
  EXPECT_EQ(writer.chunk_count(), 0u);
  const auto before = std::filesystem::file_size(path);
  writer.Write(ch, kSecond, kSecond, "m");  // a second after the chunk's first message: that chunk is written
  EXPECT_EQ(writer.chunk_count(), 1u);
  EXPECT_GT(std::filesystem::file_size(path), before);  // flushed, not held in a stdio buffer
  const McapContents prefix = ReadMcap(ReadFile(path));
  EXPECT_TRUE(prefix.problems.empty());
  EXPECT_FALSE(prefix.complete);
  EXPECT_EQ(prefix.CountOn("/x"), 10u);
  writer.Close();
  EXPECT_EQ(ReadMcap(ReadFile(path)).CountOn("/x"), 11u);
}

TEST(McapWriter, AKilledWriterLeavesItsFlushedChunks) {
  const auto path = ScratchPath("killed.mcap");
  ASSERT_TRUE(WriteAsAKilledWriter(path.string()));
  const McapContents c = ReadMcap(ReadFile(path));
  for (const std::string& p : c.problems) ADD_FAILURE() << p;
  EXPECT_FALSE(c.complete);
  EXPECT_GT(c.chunks, 10);
  // Every message of the whole chunks, in order; at most the open chunk's few are lost.
  const auto x = c.On("/x");
  EXPECT_GT(x.size(), 90u);
  EXPECT_LT(x.size(), 100u);
  for (std::size_t i = 0; i < x.size(); ++i) EXPECT_EQ(x[i]->sequence, i);
}

TEST(McapWriter, ATornLastRecordIsIgnored) {
  const auto path = ScratchPath("torn.mcap");
  {
    McapWriter writer(path.string(), {});
    const std::uint16_t ch = writer.AddChannel(writer.AddSchema("x", "protobuf", ""), "/x", "protobuf");
    writer.Write(ch, 0, 0, "first");
    writer.Flush();
    writer.Write(ch, 1, 1, "second");
  }
  const std::string whole = ReadFile(path);
  // Cut inside the second chunk.
  const std::size_t cut = whole.find("second");
  ASSERT_NE(cut, std::string::npos);
  const McapContents c = ReadMcap(whole.substr(0, cut));
  EXPECT_TRUE(c.problems.empty());
  EXPECT_EQ(c.CountOn("/x"), 1u);
  EXPECT_EQ(c.On("/x").front()->data, "first");
}

TEST(McapWriter, BadUseIsAnErrorNamingTheFile) {
  try {
    McapWriter writer("/nonexistent-dir/x.mcap", {});
    FAIL() << "opened a file in a directory that does not exist";
  } catch (const McapError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-dir/x.mcap"), std::string::npos) << e.what();
  }
  const auto path = ScratchPath("misuse.mcap");
  McapWriter writer(path.string(), {});
  EXPECT_THROW(writer.AddChannel(3, "/x", "protobuf"), McapError);  // no schema 3
  const std::uint16_t ch = writer.AddChannel(writer.AddSchema("x", "protobuf", ""), "/x", "protobuf");
  EXPECT_THROW(writer.Write(ch + 1, 0, 0, "m"), McapError);
  writer.Close();
  writer.Close();  // idempotent
  EXPECT_THROW(writer.Write(ch, 0, 0, "m"), McapError);
}

// The schema must describe the message with nothing else: build a pool from the set alone and decode with it.
TEST(RunRecording, SchemasAreSelfContainedFileDescriptorSets) {
  google::protobuf::FileDescriptorSet set;
  ASSERT_TRUE(set.ParseFromString(FileDescriptorSetOf(recording::RobotStates::descriptor())));
  ASSERT_EQ(set.file_size(), 2);
  EXPECT_EQ(set.file(0).name(), "caging/config.proto");  // imports first
  EXPECT_EQ(set.file(1).name(), "caging/recording.proto");
  google::protobuf::DescriptorPool pool;
  for (const auto& file : set.file()) ASSERT_NE(pool.BuildFile(file), nullptr) << file.name();
  EXPECT_NE(pool.FindMessageTypeByName("caging.recording.RobotStates"), nullptr);
}

TEST(RunRecording, ARunIsOnItsTopicsAsTheLogHasIt) {
  const Scene scene = LoadScene(ConfigPath("paper_scene.textproto"));
  const auto dir = ScratchPath("run");
  std::filesystem::create_directories(dir);
  Mission mission(scene, AgentKind::kFsm, 3);
  std::vector<StepRecord> records;
  {
    RunRecording rec(dir.string(), scene, {ConfigPath("paper_scene.textproto"), AgentKind::kFsm, 3, "unit-test"});
    for (int i = 0; i < 250; ++i) {
      records.push_back(mission.Step());
      rec.AddStep(records.back());
    }
    rec.AddPhaseTransition(2.5, PhaseId::kFormation, PhaseId::kGrip);
    recording::FaultEvent fault;
    fault.set_id(4);
    fault.set_kind(recording::FaultEvent::KIND_FREEZE);
    fault.set_participant("robot 1");
    fault.set_injected_time_s(2.0);
    rec.AddFault(fault);
    rec.Finish(mission.Summarize(0));
  }
  const McapContents c = ReadMcap(ReadFile(dir / RunRecording::kFileName));
  for (const std::string& p : c.problems) ADD_FAILURE() << p;
  ASSERT_TRUE(c.complete);
  EXPECT_EQ(c.library, "unit-test");
  for (const auto& [id, ch] : c.channels) {
    EXPECT_EQ(ch.message_encoding, "protobuf");
    EXPECT_EQ(c.schemas.at(ch.schema_id).encoding, "protobuf");
  }
  EXPECT_EQ(c.CountOn("/config"), 1u);
  EXPECT_EQ(c.CountOn("/obstacles"), 1u);
  EXPECT_EQ(c.CountOn("/robots/state"), 250u);
  EXPECT_EQ(c.CountOn("/phase"), 250u);
  EXPECT_EQ(c.CountOn("/object"), 250u);
  EXPECT_EQ(c.CountOn("/phase/transitions"), 1u);
  EXPECT_EQ(c.CountOn("/faults"), 1u);
  EXPECT_EQ(c.CountOn("/summary"), 1u);
  // 2.5 s of periods: a chunk for the start (config, obstacles), one per simulated second, the rest at the end.
  EXPECT_EQ(c.chunks, 1 + 3 + 1);

  recording::RunConfig config;
  ASSERT_TRUE(config.ParseFromString(c.On("/config").front()->data));
  EXPECT_EQ(config.agent(), "fsm");
  EXPECT_EQ(config.seed(), 3u);
  EXPECT_EQ(config.config_digest(), scene.digest);
  EXPECT_EQ(config.config_text(), ReadFile(ConfigPath("paper_scene.textproto")));
  recording::Obstacles obstacles;
  ASSERT_TRUE(obstacles.ParseFromString(c.On("/obstacles").front()->data));
  ASSERT_EQ(obstacles.obstacles_size(), static_cast<int>(scene.obstacles.size()));
  EXPECT_EQ(obstacles.obstacles(0).name(), scene.obstacles[0].name);

  const auto states = c.On("/robots/state");
  const auto phases = c.On("/phase");
  for (std::size_t k : {std::size_t{0}, std::size_t{123}, std::size_t{249}}) {
    const StepRecord& r = records[k];
    EXPECT_EQ(states[k]->log_time, static_cast<std::uint64_t>(std::llround(r.time_s * 1e9)));
    recording::RobotStates s;
    ASSERT_TRUE(s.ParseFromString(states[k]->data));
    ASSERT_EQ(s.robots_size(), scene.robots());
    EXPECT_EQ(s.step(), r.step);
    EXPECT_EQ(s.robots(2).pose().y(), r.pose[7]);
    EXPECT_EQ(s.robots(1).body_twist().omega_rad_s(), r.body_twist[5]);
    EXPECT_EQ(s.robots(0).wrench_requested().fx_n(), r.wrench_requested[0]);
    EXPECT_EQ(s.robots(2).wheel_torques_nm(1), r.wheel_torques[7]);
    recording::PhaseStatus p;
    ASSERT_TRUE(p.ParseFromString(phases[k]->data));
    EXPECT_EQ(p.alpha(), r.alpha);
    EXPECT_EQ(p.phase(), static_cast<int>(r.phase));
    EXPECT_EQ(p.task_errors().circle_error_size(), r.errors.has_circle ? scene.robots() : 0);
    EXPECT_EQ(p.task_errors().regulation_error_size(), r.errors.has_regulation ? 3 * scene.robots() : 0);
  }
  recording::FaultEvent fault;
  ASSERT_TRUE(fault.ParseFromString(c.On("/faults").front()->data));
  EXPECT_EQ(fault.kind(), recording::FaultEvent::KIND_FREEZE);
  EXPECT_TRUE(fault.has_injected_time_s());
  EXPECT_FALSE(fault.has_detected_time_s());  // not yet known is unset, not 0
  EXPECT_EQ(c.On("/faults").front()->log_time, 2 * kSecond);
}

TEST(RunRecording, AnUnreadableConfigIsAnErrorNamingIt) {
  const Scene scene = LoadScene(ConfigPath("paper_scene.textproto"));
  const auto dir = ScratchPath("no_config");
  std::filesystem::create_directories(dir);
  try {
    RunRecording rec(dir.string(), scene, {"/nonexistent/scene.textproto", AgentKind::kDtmc, 1, "unit-test"});
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/scene.textproto"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace caging::testing
