#include "caging/recording/run_playback.h"

#include <google/protobuf/descriptor.h>

#include <cmath>
#include <iterator>
#include <map>

#include "caging/recording/mcap_reader.h"

namespace caging {
namespace {

namespace rec = recording;

// docs/recording.md's table: each topic and the one message type it carries.
const std::map<std::string, std::string>& TopicTypes() {
  static const std::map<std::string, std::string> types = {
      {"/config", rec::RunConfig::descriptor()->full_name()},
      {"/obstacles", rec::Obstacles::descriptor()->full_name()},
      {"/robots/state", rec::RobotStates::descriptor()->full_name()},
      {"/phase", rec::PhaseStatus::descriptor()->full_name()},
      {"/object", rec::ObjectState::descriptor()->full_name()},
      {"/phase/transitions", rec::PhaseTransition::descriptor()->full_name()},
      {"/faults", rec::FaultEvent::descriptor()->full_name()},
      {"/summary", rec::RunSummary::descriptor()->full_name()},
  };
  return types;
}

// A message type of recording.proto, the schemas this program was built with.
bool KnownType(const std::string& name) {
  const google::protobuf::FileDescriptor* file = rec::RunConfig::descriptor()->file();
  for (int i = 0; i < file->message_type_count(); ++i) {
    if (file->message_type(i)->full_name() == name) return true;
  }
  return false;
}

struct Partial {
  RecordedPeriod period;
  bool robots = false, phase = false, object = false;
};

class Loader {
 public:
  explicit Loader(const std::string& path) : reader_(path) { run_.path = path; }

  RecordedRun Load() {
    McapReader::Message m;
    while (reader_.Next(&m)) Take(m);
    for (const auto& [id, channel] : reader_.channels()) Check(channel);  // also those that carried nothing
    run_.complete = reader_.complete();
    run_.torn_bytes = reader_.torn_bytes();
    if (!have_config_) Fail("no /config message: not a run's recording, or cut before its start");
    Assemble();
    return std::move(run_);
  }

 private:
  [[noreturn]] void Fail(const std::string& what) const { throw RecordingError(run_.path + ": " + what); }

  // Whether the channel's messages are played; refuses a schema this program does not know.
  bool Check(const McapReader::Channel& channel) {
    const auto verdict = checked_.find(channel.id);
    if (verdict != checked_.end()) return verdict->second;
    const auto schema = reader_.schemas().find(channel.schema_id);
    if (schema == reader_.schemas().end()) Fail("channel " + channel.topic + " has no schema");
    const std::string& type = schema->second.name;
    if (schema->second.encoding != "protobuf" || channel.message_encoding != "protobuf" || !KnownType(type)) {
      Fail("channel " + channel.topic + " has schema '" + type + "' (encoding '" + schema->second.encoding +
           "', messages '" + channel.message_encoding + "'), which is not one of caging.recording's protobuf messages");
    }
    const auto expected = TopicTypes().find(channel.topic);
    if (expected == TopicTypes().end()) {
      run_.notes.push_back("topic " + channel.topic + " (" + type + ") is not one this program plays: skipped");
      return checked_[channel.id] = false;
    }
    if (expected->second != type) {
      Fail("channel " + channel.topic + " has schema '" + type + "', but " + channel.topic + " carries " +
           expected->second);
    }
    return checked_[channel.id] = true;
  }

  template <typename Proto>
  Proto Parse(const McapReader::Message& m, const std::string& topic) {
    Proto p;
    if (!p.ParseFromString(m.data)) {
      Fail("message " + std::to_string(m.sequence) + " on " + topic + " (log time " + std::to_string(m.log_time_ns) +
           " ns) does not parse as " + Proto::descriptor()->full_name());
    }
    return p;
  }

  Partial& PeriodOf(std::int64_t step, const std::string& topic, bool Partial::*seen) {
    if (step < 0) Fail(topic + ": a negative step " + std::to_string(step));
    Partial& p = partial_[step];
    if (p.*seen) Fail(topic + ": step " + std::to_string(step) + " twice");
    p.*seen = true;
    return p;
  }

  void Take(const McapReader::Message& m) {
    const McapReader::Channel& channel = reader_.channel(m.channel_id);
    if (!Check(channel)) return;
    const std::string& topic = channel.topic;
    if (topic == "/config") {
      if (have_config_) Fail("a second /config message");
      run_.config = Parse<rec::RunConfig>(m, topic);
      have_config_ = true;
    } else if (topic == "/robots/state") {
      rec::RobotStates s = Parse<rec::RobotStates>(m, topic);
      Partial& p = PeriodOf(s.step(), topic, &Partial::robots);
      p.period.log_time_ns = m.log_time_ns;  // the period's time: the three messages are written at one instant
      p.period.robots = std::move(s);
    } else if (topic == "/phase") {
      rec::PhaseStatus s = Parse<rec::PhaseStatus>(m, topic);
      PeriodOf(s.step(), topic, &Partial::phase).period.phase = std::move(s);
    } else if (topic == "/object") {
      rec::ObjectState s = Parse<rec::ObjectState>(m, topic);
      PeriodOf(s.step(), topic, &Partial::object).period.object = std::move(s);
    } else if (topic == "/phase/transitions") {
      run_.transitions.push_back(Parse<rec::PhaseTransition>(m, topic));
    } else if (topic == "/summary") {
      if (run_.summary) Fail("a second /summary message");
      run_.summary = Parse<rec::RunSummary>(m, topic);
      summary_time_ns_ = m.log_time_ns;
    } else if (topic == "/obstacles") {
      Parse<rec::Obstacles>(m, topic);  // not played (DDS has no topic for it), but a bad one is a bad file
    } else if (topic == "/faults") {
      Parse<rec::FaultEvent>(m, topic);
    }
  }

  // Periods in step order, each whole and consistent with the config.
  void Assemble() {
    const int n = run_.config.robots();
    if (n <= 0) Fail("/config says the run had " + std::to_string(n) + " robots");
    for (auto it = partial_.begin(); it != partial_.end(); ++it) {
      Partial& p = it->second;
      const std::string step = "step " + std::to_string(it->first);
      if (!(p.robots && p.phase && p.object)) {
        const std::string missing = std::string(p.robots ? "" : " /robots/state") + (p.phase ? "" : " /phase") +
                                    (p.object ? "" : " /object");
        // A killed writer can leave its last period cut by a chunk boundary (the 1 MiB rule): that one goes.
        if (!run_.complete && std::next(it) == partial_.end()) {
          run_.notes.push_back(step + " is cut short at the end of the file (no" + missing + "): not played");
          break;
        }
        Fail(step + " has no" + missing + " message");
      }
      const RecordedPeriod& r = p.period;
      if (r.robots.robots_size() != n) {
        Fail(step + ": /robots/state has " + std::to_string(r.robots.robots_size()) + " robots, /config says " +
             std::to_string(n));
      }
      for (int i = 0; i < n; ++i) {
        if (r.robots.robots(i).robot() != i) Fail(step + ": /robots/state's robot " + std::to_string(i) + " is out of order");
        if (r.robots.robots(i).wheel_torques_nm_size() != 3) Fail(step + ": a robot without its three wheel torques");
      }
      if (r.phase.phase() < rec::PHASE_FORMATION || r.phase.phase() > rec::PHASE_WAITING) {
        Fail(step + ": /phase has phase " + std::to_string(r.phase.phase()) + ", not one a period runs in");
      }
      const rec::TaskErrors& e = r.phase.task_errors();
      for (const int size : {e.obstacle_margin_m_size(), e.collision_margin_m_size(), e.permissible_margin_m_size(),
                             e.circle_error_size()}) {
        if (size != 0 && size != n) Fail(step + ": /phase has a task error list of " + std::to_string(size) + " for " + std::to_string(n) + " robots");
      }
      if (e.regulation_error_size() != 0 && e.regulation_error_size() != 3 * n) Fail(step + ": /phase's regulation errors are not 3 per robot");
      if (e.cooperative_error_m_size() != 0 && e.cooperative_error_m_size() != 2) Fail(step + ": /phase's cooperative error is not x, y");
      if (!run_.periods.empty() && r.log_time_ns < run_.periods.back().log_time_ns) {
        Fail(step + ": its log time is before the previous period's");
      }
      run_.periods.push_back(std::move(p.period));
    }
    if (run_.summary) {
      run_.end_log_time_ns = summary_time_ns_;
    } else if (!run_.periods.empty()) {
      run_.end_log_time_ns =
          run_.periods.back().log_time_ns + static_cast<std::uint64_t>(std::llround(run_.config.dt_s() * 1e9));
    }
    if (!run_.periods.empty() && run_.end_log_time_ns < run_.periods.back().log_time_ns) {
      run_.end_log_time_ns = run_.periods.back().log_time_ns;
    }
  }

  McapReader reader_;
  RecordedRun run_;
  bool have_config_ = false;
  std::uint64_t summary_time_ns_ = 0;
  std::map<std::uint16_t, bool> checked_;
  std::map<std::int64_t, Partial> partial_;
};

}  // namespace

RecordedRun ReadRunRecording(const std::string& mcap_path) { return Loader(mcap_path).Load(); }

}  // namespace caging
