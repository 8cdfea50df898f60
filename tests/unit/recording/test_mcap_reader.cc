// The MCAP reader of the io library (McapReader) and a run's recording read back for playing it (ReadRunRecording).
// What the writer wrote must come back, and the tests' own reader (mcap_test_reader.h, written apart from both)
// is the referee: on every file, whole or cut at any byte, both readers must yield the same messages.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "caging/io/config.h"
#include "caging/recording/mcap_reader.h"
#include "caging/mission/mission.h"
#include "caging/recording/run_playback.h"
#include "caging/recording/run_recording.h"
#include "mcap_test_reader.h"
#include "test_files.h"

namespace caging::testing {
namespace {

namespace fs = std::filesystem;

void Spit(const fs::path& path, const std::string& bytes) { std::ofstream(path, std::ios::binary) << bytes; }

struct Read {
  std::vector<McapReader::Message> messages;
  bool complete = false;
  std::uint64_t torn = 0;
  std::uint32_t chunks = 0;
};

Read ReadAll(const fs::path& path) {
  McapReader reader(path.string());
  Read r;
  McapReader::Message m;
  while (reader.Next(&m)) r.messages.push_back(m);
  EXPECT_FALSE(reader.Next(&m)) << "reading on after the end";
  r.complete = reader.complete();
  r.torn = reader.torn_bytes();
  r.chunks = reader.chunks_read();
  return r;
}

// Two channels, small chunks (many of them), a few hundred messages with varied payloads.
void WriteSample(const fs::path& path) {
  McapWriter::Options options;
  options.chunk_size_bytes = 300;
  options.profile = "test-profile";
  McapWriter writer(path.string(), options);
  const std::uint16_t s = writer.AddSchema("test.A", "protobuf", std::string("\x0a\x00\xff", 3));
  const std::uint16_t a = writer.AddChannel(s, "/a", "protobuf", {{"k", "v"}, {"x", ""}});
  const std::uint16_t b = writer.AddChannel(s, "/b", "json");
  for (int i = 0; i < 200; ++i) {
    writer.Write(a, 1000 + i, 5000 + i, "a" + std::to_string(i));
    if (i % 3 == 0) writer.Write(b, 1000 + i, 1000 + i, std::string(i % 40, static_cast<char>(i)));
  }
  writer.Close();
}

TEST(McapReader, ReadsBackWhatTheWriterWrote) {
  const auto path = ScratchPath("sample.mcap");
  WriteSample(path);
  McapReader reader(path.string());
  EXPECT_EQ(reader.profile(), "test-profile");
  EXPECT_EQ(reader.library(), "caging");
  std::vector<McapReader::Message> a, b;
  McapReader::Message m;
  while (reader.Next(&m)) (reader.channel(m.channel_id).topic == "/a" ? a : b).push_back(m);
  EXPECT_TRUE(reader.complete());
  EXPECT_EQ(reader.torn_bytes(), 0u);
  EXPECT_GT(reader.chunks_read(), 10u);
  ASSERT_EQ(reader.schemas().size(), 1u);
  EXPECT_EQ(reader.schemas().at(1).name, "test.A");
  EXPECT_EQ(reader.schemas().at(1).data, std::string("\x0a\x00\xff", 3));
  ASSERT_EQ(reader.channels().size(), 2u);
  EXPECT_EQ(reader.channels().at(1).metadata, (std::map<std::string, std::string>{{"k", "v"}, {"x", ""}}));
  EXPECT_EQ(reader.channels().at(2).message_encoding, "json");
  ASSERT_EQ(a.size(), 200u);
  ASSERT_EQ(b.size(), 67u);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].data, "a" + std::to_string(i));
    EXPECT_EQ(a[i].sequence, i);
    EXPECT_EQ(a[i].log_time_ns, 1000 + i);
    EXPECT_EQ(a[i].publish_time_ns, 5000 + i);
  }
  for (std::size_t j = 0; j < b.size(); ++j) {
    const int i = static_cast<int>(3 * j);
    EXPECT_EQ(b[j].data, std::string(i % 40, static_cast<char>(i)));
  }
}

// A killed writer's file ends anywhere. Cut at every byte: the reader never fails, yields exactly the messages the
// independent reader finds in the whole chunks of that prefix, and reports the rest as torn.
TEST(McapReader, ReadsEveryPrefixOfAFileAsTheIndependentReaderDoes) {
  const auto path = ScratchPath("whole.mcap");
  WriteSample(path);
  const std::string whole = ReadFile(path);
  const auto cut_path = ScratchPath("cut.mcap");
  std::size_t previous = 0;
  bool shrank = false;
  // From the end of the Header on (a file cut inside its Header holds nothing and is refused: see below).
  std::uint64_t header_length = 0;
  for (int i = 0; i < 8; ++i) header_length |= std::uint64_t(static_cast<unsigned char>(whole[9 + i])) << (8 * i);
  const std::size_t header_end = 8 + 9 + header_length;
  Spit(cut_path, whole.substr(0, header_end - 1));
  EXPECT_THROW(McapReader{cut_path.string()}, McapError);
  // Longest first, each shorter by a byte: truncating one file is much cheaper than writing thousands.
  Spit(cut_path, whole);
  for (std::size_t cut = whole.size() - 1; cut >= header_end; --cut) {
    ASSERT_EQ(truncate(cut_path.c_str(), static_cast<off_t>(cut)), 0);
    // (Its `problems` may list a chunk whose message indexes were cut off: the messages are what matters here.)
    const McapContents expected = ReadMcap(whole.substr(0, cut));
    Read got;
    try {
      got = ReadAll(cut_path);
    } catch (const McapError& e) {
      FAIL() << "cut at " << cut << ": " << e.what();
    }
    ASSERT_EQ(got.messages.size(), expected.messages.size()) << "cut at " << cut;
    for (std::size_t k = 0; k < got.messages.size(); ++k) {
      ASSERT_EQ(got.messages[k].data, expected.messages[k].data) << "cut at " << cut << ", message " << k;
      ASSERT_EQ(got.messages[k].log_time_ns, expected.messages[k].log_time);
    }
    EXPECT_FALSE(got.complete) << "cut at " << cut;
    EXPECT_EQ(static_cast<int>(got.chunks), expected.chunks) << "cut at " << cut;
    // The messages only ever shrink with the prefix, a chunk at a time.
    if (cut == whole.size() - 1) {
      EXPECT_EQ(got.messages.size(), 267u) << "a file cut in its summary has them all";
    } else {
      EXPECT_LE(got.messages.size(), previous) << "cut at " << cut;
    }
    shrank = shrank || got.messages.size() < previous;
    previous = got.messages.size();
  }
  EXPECT_TRUE(shrank);
  EXPECT_EQ(previous, 0u) << "right after the Header: no message";
  EXPECT_EQ(ReadAll(path).torn, 0u);
}

TEST(McapReader, AKilledWritersFileIsReadUpToItsLastWholeChunk) {
  const auto path = ScratchPath("killed.mcap");
  ASSERT_TRUE(WriteAsAKilledWriter(path.string()));
  const Read got = ReadAll(path);
  EXPECT_FALSE(got.complete);
  EXPECT_GT(got.messages.size(), 90u);
  EXPECT_LT(got.messages.size(), 100u);
  for (std::size_t i = 0; i < got.messages.size(); ++i) EXPECT_EQ(got.messages[i].sequence, i);
  EXPECT_EQ(got.messages.size(), ReadMcap(ReadFile(path)).messages.size());
}

// A torn record in the middle of a chunk's bytes is the end of the file; a chunk that is whole but wrong is not.
TEST(McapReader, ACorruptedChunkIsAnErrorNamingTheFileAndTheOffset) {
  const auto path = ScratchPath("corrupt.mcap");
  const std::string bytes = WriteWithACorruptedChunk(path.string());
  ASSERT_EQ(bytes.find("payload-5"), std::string::npos) << "the damage was not done";
  Spit(path, bytes);
  try {
    ReadAll(path);
    FAIL() << "read a chunk whose CRC is wrong";
  } catch (const McapError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path.string()), std::string::npos) << what;
    EXPECT_NE(what.find("chunk CRC"), std::string::npos) << what;
    EXPECT_NE(what.find("offset "), std::string::npos) << what;
  }
}

TEST(McapReader, ADamagedDataSectionFailsItsCrcAtDataEnd) {
  const auto path = ScratchPath("data_crc.mcap");
  {
    McapWriter writer(path.string(), {"", "lib"});
    writer.AddChannel(writer.AddSchema("x", "protobuf", "schema-bytes"), "/x", "protobuf");
  }
  std::string bytes = ReadFile(path);
  const std::size_t at = bytes.find("schema-bytes");  // outside any chunk: only the data CRC covers it
  ASSERT_NE(at, std::string::npos);
  bytes[at] = 'S';
  Spit(path, bytes);
  try {
    ReadAll(path);
    FAIL() << "no error";
  } catch (const McapError& e) {
    EXPECT_NE(std::string(e.what()).find("data section's CRC"), std::string::npos) << e.what();
  }
}

TEST(McapReader, AFileThatIsNotMcapIsRefusedNamingIt) {
  const auto text = ScratchPath("text.mcap");
  Spit(text, "step,t_s,phase\n0,0,formation\n");
  for (const fs::path& path : {text, ScratchPath("missing.mcap"), fs::temp_directory_path()}) {
    try {
      McapReader reader(path.string());
      FAIL() << path << " opened";
    } catch (const McapError& e) {
      EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
    }
  }
  const auto magic_only = ScratchPath("magic_only.mcap");
  Spit(magic_only, McapMagic());
  EXPECT_THROW(McapReader{magic_only.string()}, McapError);
}

// A run recorded by RunRecording, played back: every period's three messages as the mission produced them.
class RunPlayback : public ::testing::Test {
 protected:
  void SetUp() override {
    scene_ = LoadScene(ConfigPath("paper_scene.textproto"));
    dir_ = ScratchPath("run");
    fs::create_directories(dir_);
    Mission mission(scene_, AgentKind::kDtmc, 2);
    RunRecording rec(dir_.string(), scene_, {ConfigPath("paper_scene.textproto"), AgentKind::kDtmc, 2, "unit-test"});
    for (int i = 0; i < 300; ++i) {
      records_.push_back(mission.Step());
      rec.AddStep(records_.back());
    }
    rec.AddPhaseTransition(3.0, PhaseId::kFormation, PhaseId::kGrip);
    rec.Finish(mission.Summarize(0));
    path_ = dir_ / RunRecording::kFileName;
  }
  Scene scene_;
  fs::path dir_, path_;
  std::vector<StepRecord> records_;
};

TEST_F(RunPlayback, EveryPeriodComesBackWithItsConfigTransitionsAndSummary) {
  const RecordedRun run = ReadRunRecording(path_.string());
  EXPECT_TRUE(run.complete);
  EXPECT_TRUE(run.notes.empty());
  EXPECT_EQ(run.config.config_digest(), scene_.digest);
  EXPECT_EQ(run.config.robots(), 3);
  ASSERT_EQ(run.periods.size(), records_.size());
  for (std::size_t k = 0; k < records_.size(); ++k) {
    const StepRecord& r = records_[k];
    const RecordedPeriod& p = run.periods[k];
    ASSERT_EQ(p.robots.step(), r.step);
    EXPECT_EQ(p.log_time_ns, static_cast<std::uint64_t>(std::llround(r.time_s * 1e9)));
    EXPECT_EQ(p.robots.robots(1).pose().x(), r.pose[3]);
    EXPECT_EQ(p.robots.robots(2).body_twist().omega_rad_s(), r.body_twist[8]);
    EXPECT_EQ(p.robots.robots(0).wheel_torques_nm(2), r.wheel_torques[2]);
    EXPECT_EQ(p.phase.alpha(), r.alpha);
    EXPECT_EQ(p.object.velocity().y(), r.object.velocity.y());
  }
  ASSERT_EQ(run.transitions.size(), 1u);
  EXPECT_EQ(run.transitions[0].to(), recording::PHASE_GRIP);
  ASSERT_TRUE(run.summary.has_value());
  EXPECT_EQ(run.summary->steps(), 300);
  EXPECT_GE(run.end_log_time_ns, run.periods.back().log_time_ns);
}

TEST_F(RunPlayback, AKilledRunIsReadUpToItsLastWholeSecond) {
  const std::string whole = ReadFile(path_);
  const auto cut = dir_ / "cut.mcap";
  Spit(cut, whole.substr(0, whole.size() * 2 / 3));
  const RecordedRun run = ReadRunRecording(cut.string());
  EXPECT_FALSE(run.complete);
  EXPECT_GT(run.torn_bytes, 0u);
  EXPECT_FALSE(run.summary.has_value());
  // The chunks end on simulated seconds (100 periods): the whole ones are there, the torn one is not.
  EXPECT_EQ(run.periods.size() % 100, 0u);
  EXPECT_GE(run.periods.size(), 100u);
  EXPECT_LT(run.periods.size(), records_.size());
  for (std::size_t k = 0; k < run.periods.size(); ++k) EXPECT_EQ(run.periods[k].robots.step(), static_cast<long>(k));
  EXPECT_EQ(run.end_log_time_ns, run.periods.back().log_time_ns + 10000000u) << "one period after the last";
}

// A file whose channels are ours in name but not in type, or not ours at all.
void WriteForeign(const fs::path& path, const std::string& topic, const std::string& type, bool with_config = true) {
  McapWriter writer(path.string(), {});
  if (with_config) {
    const auto d = recording::RunConfig::descriptor();
    const std::uint16_t ch = writer.AddChannel(writer.AddSchema(d->full_name(), "protobuf", FileDescriptorSetOf(d)),
                                               "/config", "protobuf");
    recording::RunConfig config;
    config.set_robots(3);
    writer.Write(ch, 0, 0, config.SerializeAsString());
  }
  const std::uint16_t ch = writer.AddChannel(writer.AddSchema(type, "protobuf", ""), topic, "protobuf");
  writer.Write(ch, 0, 0, "");
  writer.Close();
}

TEST(RunPlaybackInput, AnUnknownSchemaIsRefusedNamingTheTopicAndTheSchema) {
  const auto path = ScratchPath("foreign.mcap");
  WriteForeign(path, "/robots/state", "geometry_msgs.Pose");
  try {
    ReadRunRecording(path.string());
    FAIL() << "no error";
  } catch (const RecordingError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path.string()), std::string::npos) << what;
    EXPECT_NE(what.find("/robots/state"), std::string::npos) << what;
    EXPECT_NE(what.find("geometry_msgs.Pose"), std::string::npos) << what;
  }
  // One of ours, on the wrong topic.
  WriteForeign(path, "/phase", "caging.recording.ObjectState");
  try {
    ReadRunRecording(path.string());
    FAIL() << "no error";
  } catch (const RecordingError& e) {
    EXPECT_NE(std::string(e.what()).find("/phase carries caging.recording.PhaseStatus"), std::string::npos)
        << e.what();
  }
  // One of ours on a topic the table does not have: skipped, said so.
  WriteForeign(path, "/extra", "caging.recording.ObjectState");
  const RecordedRun run = ReadRunRecording(path.string());
  ASSERT_EQ(run.notes.size(), 1u);
  EXPECT_NE(run.notes[0].find("/extra"), std::string::npos);
}

TEST(RunPlaybackInput, ARecordingWithoutConfigOrWithAPartialPeriodIsRefused) {
  const auto path = ScratchPath("no_config.mcap");
  WriteForeign(path, "/object", "caging.recording.ObjectState", false);
  try {
    ReadRunRecording(path.string());
    FAIL() << "no error";
  } catch (const RecordingError& e) {
    EXPECT_NE(std::string(e.what()).find("no /config"), std::string::npos) << e.what();
  }
  // A complete file whose step 0 has its /object but neither /robots/state nor /phase.
  WriteForeign(path, "/object", "caging.recording.ObjectState", true);
  try {
    ReadRunRecording(path.string());
    FAIL() << "no error";
  } catch (const RecordingError& e) {
    EXPECT_NE(std::string(e.what()).find("step 0 has no /robots/state /phase message"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace caging::testing
