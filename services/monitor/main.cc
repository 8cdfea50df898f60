// caging-monitor: a DDS participant for operators. It shows which participants and robots are alive, the phase and
// alpha, each topic's rate and latency, and the coordinator's account of faults (a held period, missing and late
// robots); live in the terminal, or once as JSON for scripts.
//
//   caging-monitor [--domain D] [--transport shm|udp] [--discovery-server IP:PORT] [--profiles FILE]
//                  [--json] [--duration S]
//
// Latencies are from the publisher's steady-clock stamp to arrival here: meaningful on one host only. Fast DDS
// statistics topics (_fastdds_statistics_*) that participants publish are listed with their writers, for the DDS
// tools that read them.
// Exit code: 0, 2 for bad flags, 3 when it cannot take part in the domain (its participant or a reader not made).
#include <fastdds/dds/domain/DomainParticipantListener.hpp>

#include <algorithm>
#include <cstdio>
#include <iostream>
#include <map>
#include <set>
#include <sstream>
#include <unistd.h>

#include "wire.h"

namespace {

using namespace caging;
namespace fdds = eprosima::fastdds::dds;


// Fast DDS's own statistics topics, which a participant publishes when its profile switches them on (the property
// fastdds.statistics; deploy/qos/caging_profiles.xml says how).
constexpr const char* kStatisticsTopicPrefix = "_fastdds_statistics_";

// Which participants DDS discovery sees, by name, and who writes Fast DDS statistics topics.
class Discovery : public fdds::DomainParticipantListener {
 public:
  void on_participant_discovery(fdds::DomainParticipant*, eprosima::fastrtps::rtps::ParticipantDiscoveryInfo&& info) override {
    using Status = eprosima::fastrtps::rtps::ParticipantDiscoveryInfo::DISCOVERY_STATUS;
    std::lock_guard<std::mutex> lock(mutex_);
    const std::string name = info.info.m_participantName.to_string();
    if (info.status == Status::DISCOVERED_PARTICIPANT) {
      alive_.insert(name);
    } else if (info.status == Status::REMOVED_PARTICIPANT || info.status == Status::DROPPED_PARTICIPANT) {
      alive_.erase(name);
    }
  }
  void on_publisher_discovery(fdds::DomainParticipant*, eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override {
    using Status = eprosima::fastrtps::rtps::WriterDiscoveryInfo::DISCOVERY_STATUS;
    const std::string topic = info.info.topicName().to_string();
    if (topic.rfind(kStatisticsTopicPrefix, 0) != 0) return;
    std::ostringstream guid;
    guid << info.info.guid();
    std::lock_guard<std::mutex> lock(mutex_);
    if (info.status == Status::REMOVED_WRITER) {
      statistics_writers_.erase(guid.str());
    } else {
      statistics_writers_[guid.str()] = topic;
    }
  }
  std::set<std::string> alive() {
    std::lock_guard<std::mutex> lock(mutex_);
    return alive_;
  }
  // Writers per statistics topic.
  std::map<std::string, int> statistics_topics() {
    std::lock_guard<std::mutex> lock(mutex_);
    std::map<std::string, int> writers;
    for (const auto& [guid, topic] : statistics_writers_) ++writers[topic];
    return writers;
  }

 private:
  std::mutex mutex_;
  std::set<std::string> alive_;
  std::map<std::string, std::string> statistics_writers_;  // topic by writer GUID
};

struct TopicFigures {
  long samples = 0;
  std::vector<double> latency_us;
  void Add(std::uint64_t stamp_ns) {
    ++samples;
    if (stamp_ns > 0) latency_us.push_back((static_cast<double>(wire::NowNs()) - static_cast<double>(stamp_ns)) * 1e-3);
  }
  double Percentile(double p) {
    if (latency_us.empty()) return 0;
    std::sort(latency_us.begin(), latency_us.end());
    return latency_us[static_cast<size_t>(p * (latency_us.size() - 1))];
  }
};

std::string JsonList(const std::vector<int32_t>& values) {
  std::string list = "[";
  for (size_t k = 0; k < values.size(); ++k) list += (k ? ", " : "") + std::to_string(values[k]);
  return list + "]";
}

std::string Hex(std::uint64_t v) {
  char b[20];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(v));
  return b;
}

// What the monitor has heard, and its reports of it.
class Monitor {
 public:
  explicit Monitor(const caging::dds::BusOptions& bus_options)
      : domain_(bus_options.domain),
        bus_("monitor-" + std::to_string(getpid()), bus_options, &discovery_),
        announcements_(bus_, wire::kAnnounceTopic, "announce"),
        states_(bus_, wire::kRobotStateTopic, "watch"),
        environment_(bus_, wire::kEnvironmentTopic, "watch"),
        commands_(bus_, wire::kCommandTopic, "watch"),
        status_(bus_, wire::kStatusTopic, "watch") {}

  // --json: listens for `duration_s`, then reports once.
  void ReportOnce(double duration_s) {
    const auto start = std::chrono::steady_clock::now();
    while (!wire::StopRequested() &&
           std::chrono::steady_clock::now() - start < std::chrono::duration<double>(duration_s)) {
      Listen(std::chrono::milliseconds(20));
    }
    std::cout << JsonReport(duration_s) << std::flush;
  }

  // Live: a report every second until Ctrl-C, each of the second before.
  void ReportLive() {
    auto window_start = std::chrono::steady_clock::now();
    while (!wire::StopRequested()) {
      Listen(std::chrono::milliseconds(50));
      const double window = std::chrono::duration<double>(std::chrono::steady_clock::now() - window_start).count();
      if (window >= 1.0) {
        std::cout << TextReport(window) << std::flush;
        topics_.clear();
        window_start = std::chrono::steady_clock::now();
      }
    }
  }

 private:
  // Waits for anything to arrive, so that latencies are measured at arrival, not at the next poll; then takes it.
  void Listen(std::chrono::milliseconds at_most) {
    bus_.WaitUntil(
        [&] {
          return !announcements_.queue().empty() || !states_.queue().empty() || !environment_.queue().empty() ||
                 !commands_.queue().empty() || !status_.queue().empty() || wire::StopRequested();
        },
        at_most);
    std::lock_guard<std::mutex> lock(bus_.mutex());
    for (auto& q = announcements_.queue(); !q.empty(); q.pop_front()) {
      who_[q.front().participant().to_string()] = q.front();
    }
    for (auto& q = states_.queue(); !q.empty(); q.pop_front()) {
      topics_[wire::kRobotStateTopic].Add(q.front().stamp_ns());
      robot_tick_[static_cast<int>(q.front().robot_id())] = q.front().tick();
    }
    for (auto& q = environment_.queue(); !q.empty(); q.pop_front()) {
      topics_[wire::kEnvironmentTopic].Add(q.front().stamp_ns());
    }
    for (auto& q = commands_.queue(); !q.empty(); q.pop_front()) topics_[wire::kCommandTopic].Add(q.front().stamp_ns());
    for (auto& q = status_.queue(); !q.empty(); q.pop_front()) {
      topics_[wire::kStatusTopic].Add(0);
      // The leading coordinator's (a replaced one may report on until it hears of its successor, and end a
      // mission it no longer leads).
      if (coordinator_lead_.Accept(wire::LeadOf(q.front()))) last_status_ = q.front();
    }
  }

  std::string JsonReport(double window_s) {
    const std::set<std::string> alive = discovery_.alive();
    std::ostringstream o;
    o << "{\"domain\": " << domain_ << ", \"window_s\": " << window_s << ", \"participants\": [";
    bool first = true;
    std::set<std::string> names(alive.begin(), alive.end());
    for (const auto& [name, a] : who_) names.insert(name);
    for (const std::string& name : names) {
      if (name.rfind("monitor-", 0) == 0) continue;
      const auto it = who_.find(name);
      o << (first ? "" : ", ") << "{\"name\": \"" << name << "\", \"alive\": "
        << (alive.count(name) ? "true" : "false");
      if (it != who_.end()) {
        o << ", \"role\": \"" << it->second.role().to_string() << "\", \"pid\": " << it->second.pid()
          << ", \"robot_id\": " << it->second.robot_id() << ", \"config_digest\": \"" << Hex(it->second.config_digest())
          << "\"";
      }
      o << "}";
      first = false;
    }
    o << "], \"robots\": [";
    first = true;
    for (const auto& [id, tick] : robot_tick_) {
      o << (first ? "" : ", ") << "{\"id\": " << id << ", \"alive\": "
        << (alive.count(replication::ParticipantId::Robot(id).Name()) ? "true" : "false")
        << ", \"last_tick\": " << tick << "}";
      first = false;
    }
    o << "], \"phase\": ";
    if (last_status_) {
      const msg::StepStatus& s = *last_status_;
      o << "\"" << PhaseName(static_cast<PhaseId>(s.phase())) << "\", \"alpha\": " << s.alpha()
        << ", \"tick\": " << s.tick() << ", \"finished\": " << (s.finished() ? "true" : "false")
        << ", \"coordinator\": " << s.coordinator_id() << ", \"coordinator_term\": " << s.coordinator_term()
        << ", \"held\": " << (s.held() ? "true" : "false") << ", \"missing_robots\": " << JsonList(s.missing_robots())
        << ", \"environment_missing\": " << (s.environment_missing() ? "true" : "false")
        << ", \"late_robots\": " << JsonList(s.late_robots());
    } else {
      o << "null";
    }
    o << ", \"topics\": {";
    first = true;
    for (auto& [name, t] : topics_) {
      o << (first ? "" : ", ") << "\"" << name << "\": {\"samples\": " << t.samples << ", \"rate_hz\": "
        << t.samples / window_s << ", \"latency_us_p50\": " << t.Percentile(0.5) << ", \"latency_us_p99\": "
        << t.Percentile(0.99) << "}";
      first = false;
    }
    o << "}, \"statistics_topics\": {";
    first = true;
    for (const auto& [topic, writers] : discovery_.statistics_topics()) {
      o << (first ? "" : ", ") << "\"" << topic << "\": " << writers;
      first = false;
    }
    o << "}}\n";
    return o.str();
  }

  std::string TextReport(double window_s) {
    const std::set<std::string> alive = discovery_.alive();
    std::ostringstream o;
    o << "participants alive: " << alive.size() << "  ";
    for (const std::string& name : alive) o << name << " ";
    o << "\n";
    if (last_status_) {
      const msg::StepStatus& s = *last_status_;
      o << "phase " << PhaseName(static_cast<PhaseId>(s.phase())) << "  alpha " << s.alpha() << "  tick " << s.tick()
        << "  coordinator " << s.coordinator_id() << " (term " << s.coordinator_term() << ")\n";
      if (s.held()) {
        o << "  HELD (safe stop): missing robots " << JsonList(s.missing_robots())
          << (s.environment_missing() ? " and the environment" : "") << "\n";
      }
      if (!s.late_robots().empty()) o << "  late robots " << JsonList(s.late_robots()) << "\n";
    }
    for (auto& [name, t] : topics_) {
      char line[200];
      std::snprintf(line, sizeof line, "  %-22s %8.1f Hz   latency p50 %8.1f us  p99 %8.1f us\n", name.c_str(),
                    t.samples / window_s, t.Percentile(0.5), t.Percentile(0.99));
      o << line;
    }
    const std::map<std::string, int> statistics = discovery_.statistics_topics();
    if (!statistics.empty()) {
      int writers = 0;
      for (const auto& [topic, count] : statistics) writers += count;
      o << "  Fast DDS statistics: " << statistics.size() << " topics, " << writers << " writers\n";
    }
    return o.str();
  }

  const int domain_;
  Discovery discovery_;  // before the bus, whose participant calls it
  caging::dds::Bus bus_;
  caging::dds::Reader<msg::AnnouncePubSubType> announcements_;
  caging::dds::Reader<msg::RobotStatePubSubType> states_;
  caging::dds::Reader<msg::TeamMeasurementPubSubType> environment_;
  caging::dds::Reader<msg::TeamCommandPubSubType> commands_;
  caging::dds::Reader<msg::StepStatusPubSubType> status_;

  std::map<std::string, msg::Announce> who_;       // by participant name, as each announced itself
  std::map<std::string, TopicFigures> topics_;     // of the window
  std::map<int, std::uint64_t> robot_tick_;        // each robot's newest state's tick
  std::optional<msg::StepStatus> last_status_;     // the leading coordinator's newest
  wire::LeadFilter coordinator_lead_;
};

}  // namespace

int main(int argc, char** argv) {
  wire::InstallStopSignals();
  caging::dds::BusOptions bus_options;
  bool json = false;
  double duration_s = 2.0;
  try {
    std::vector<Flag> declared = wire::BusFlags();
    declared.push_back({"--json", "", "one report as JSON after --duration, then exit (default: a live table)"});
    declared.push_back({"--duration", "S", "how long --json watches (default 2 s)"});
    const CommandLine flags("caging-monitor", "Watches a mission on the bus: who is there, the phase, the rates.",
                            argc, argv, declared);
    if (flags.help_asked()) {
      std::cout << flags.help();
      return 0;
    }
    bus_options = wire::ReadBusOptions(flags);
    json = flags.has("--json");
    duration_s = flags.GetNumber("--duration", 2.0);
    if (!(duration_s > 0 && duration_s < 3600)) {
      throw UsageError("--duration must lie in (0, 3600) s, got '" + flags.Get("--duration", "") + "'");
    }
  } catch (const std::exception& e) {
    std::cerr << "caging-monitor: " << e.what() << "\n";
    return 2;
  }
  try {
    Monitor monitor(bus_options);
    if (json) {
      monitor.ReportOnce(duration_s);
    } else {
      monitor.ReportLive();
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "caging-monitor: " << e.what() << "\n";
    return 3;
  }
}
