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
// Exit code: 0, or 2 for bad flags.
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
    if (stamp_ns > 0) latency_us.push_back((static_cast<double>(caging::dds::NowNs()) - static_cast<double>(stamp_ns)) * 1e-3);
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

}  // namespace

int main(int argc, char** argv) {
  wire::InstallStopSignals();
  caging::dds::BusOptions bus_options;
  bool json = false;
  double duration_s = 2.0;
  try {
    std::vector<std::string> value_flags = wire::BusValueFlags();
    value_flags.push_back("--duration");
    const CommandLine flags(argc, argv, value_flags, {"--json"});
    bus_options = wire::ReadBusOptions(flags);
    json = flags.has("--json");
    duration_s = std::stod(flags.Get("--duration", "2"));
    if (!(duration_s > 0 && duration_s < 3600)) throw UsageError("--duration must lie in (0, 3600) s");
  } catch (const std::exception& e) {
    std::cerr << "caging-monitor: " << e.what() << "\n";
    return 2;
  }
  try {
    Discovery discovery;
    caging::dds::Bus bus("monitor-" + std::to_string(getpid()), bus_options, &discovery);
    caging::dds::Reader<msg::AnnouncePubSubType> announcements(bus, wire::kAnnounceTopic, "announce");
    caging::dds::Reader<msg::RobotStatePubSubType> states(bus, wire::kRobotStateTopic, "watch");
    caging::dds::Reader<msg::TeamMeasurementPubSubType> environment(bus, wire::kEnvironmentTopic, "watch");
    caging::dds::Reader<msg::TeamCommandPubSubType> commands(bus, wire::kCommandTopic, "watch");
    caging::dds::Reader<msg::StepStatusPubSubType> status(bus, wire::kStatusTopic, "watch");

    std::map<std::string, msg::Announce> who;
    std::map<std::string, TopicFigures> topics;
    std::map<int, std::uint64_t> robot_tick;
    std::optional<msg::StepStatus> last_status;
    wire::LeadFilter coordinator_lead;
    auto drain = [&] {
      std::lock_guard<std::mutex> lock(bus.mutex());
      for (auto& q = announcements.queue(); !q.empty(); q.pop_front()) who[q.front().participant().to_string()] = q.front();
      for (auto& q = states.queue(); !q.empty(); q.pop_front()) {
        topics[wire::kRobotStateTopic].Add(q.front().stamp_ns());
        robot_tick[static_cast<int>(q.front().robot_id())] = q.front().tick();
      }
      for (auto& q = environment.queue(); !q.empty(); q.pop_front()) topics[wire::kEnvironmentTopic].Add(q.front().stamp_ns());
      for (auto& q = commands.queue(); !q.empty(); q.pop_front()) topics[wire::kCommandTopic].Add(q.front().stamp_ns());
      for (auto& q = status.queue(); !q.empty(); q.pop_front()) {
        topics[wire::kStatusTopic].Add(0);
        // The leading coordinator's (a replaced one may report on until it hears of its successor, and end a
        // mission it no longer leads).
        if (coordinator_lead.Accept(wire::LeadOf(q.front()))) last_status = q.front();
      }
    };
    // Wake as soon as anything arrives, so that latencies are measured at arrival, not at the next poll.
    auto anything = [&] {
      return !announcements.queue().empty() || !states.queue().empty() || !environment.queue().empty() ||
             !commands.queue().empty() || !status.queue().empty() || wire::StopRequested();
    };
    const auto start = std::chrono::steady_clock::now();
    auto report = [&](double window_s) {
      const std::set<std::string> alive = discovery.alive();
      const std::map<std::string, int> statistics = discovery.statistics_topics();
      std::ostringstream o;
      if (json) {
        o << "{\"domain\": " << bus_options.domain << ", \"window_s\": " << window_s << ", \"participants\": [";
        bool first = true;
        std::set<std::string> names(alive.begin(), alive.end());
        for (const auto& [name, a] : who) names.insert(name);
        for (const std::string& name : names) {
          if (name.rfind("monitor-", 0) == 0) continue;
          const auto it = who.find(name);
          o << (first ? "" : ", ") << "{\"name\": \"" << name << "\", \"alive\": " << (alive.count(name) ? "true" : "false");
          if (it != who.end()) {
            o << ", \"role\": \"" << it->second.role().to_string() << "\", \"pid\": " << it->second.pid()
              << ", \"robot_id\": " << it->second.robot_id() << ", \"config_digest\": \"" << Hex(it->second.config_digest()) << "\"";
          }
          o << "}";
          first = false;
        }
        o << "], \"robots\": [";
        first = true;
        for (const auto& [id, tick] : robot_tick) {
          o << (first ? "" : ", ") << "{\"id\": " << id << ", \"alive\": "
            << (alive.count("robot-" + std::to_string(id)) ? "true" : "false") << ", \"last_tick\": " << tick << "}";
          first = false;
        }
        o << "], \"phase\": ";
        if (last_status) {
          o << "\"" << PhaseName(static_cast<PhaseId>(last_status->phase())) << "\", \"alpha\": " << last_status->alpha()
            << ", \"tick\": " << last_status->tick() << ", \"finished\": " << (last_status->finished() ? "true" : "false")
            << ", \"coordinator\": " << last_status->coordinator_id()
            << ", \"coordinator_term\": " << last_status->coordinator_term() << ", \"held\": " << (last_status->held() ? "true" : "false")
            << ", \"missing_robots\": " << JsonList(last_status->missing_robots())
            << ", \"environment_missing\": " << (last_status->environment_missing() ? "true" : "false")
            << ", \"late_robots\": " << JsonList(last_status->late_robots());
        } else {
          o << "null";
        }
        o << ", \"topics\": {";
        first = true;
        for (auto& [name, t] : topics) {
          o << (first ? "" : ", ") << "\"" << name << "\": {\"samples\": " << t.samples << ", \"rate_hz\": "
            << t.samples / window_s << ", \"latency_us_p50\": " << t.Percentile(0.5) << ", \"latency_us_p99\": "
            << t.Percentile(0.99) << "}";
          first = false;
        }
        o << "}, \"statistics_topics\": {";
        first = true;
        for (const auto& [topic, writers] : statistics) {
          o << (first ? "" : ", ") << "\"" << topic << "\": " << writers;
          first = false;
        }
        o << "}}\n";
      } else {
        o << "participants alive: " << alive.size() << "  ";
        for (const std::string& name : alive) o << name << " ";
        o << "\n";
        if (last_status) {
          o << "phase " << PhaseName(static_cast<PhaseId>(last_status->phase())) << "  alpha " << last_status->alpha()
            << "  tick " << last_status->tick() << "  coordinator " << last_status->coordinator_id() << " (term "
            << last_status->coordinator_term() << ")\n";
          if (last_status->held()) {
            o << "  HELD (safe stop): missing robots " << JsonList(last_status->missing_robots())
              << (last_status->environment_missing() ? " and the environment" : "") << "\n";
          }
          if (!last_status->late_robots().empty()) o << "  late robots " << JsonList(last_status->late_robots()) << "\n";
        }
        for (auto& [name, t] : topics) {
          char line[200];
          std::snprintf(line, sizeof line, "  %-22s %8.1f Hz   latency p50 %8.1f us  p99 %8.1f us\n", name.c_str(),
                        t.samples / window_s, t.Percentile(0.5), t.Percentile(0.99));
          o << line;
        }
        if (!statistics.empty()) {
          int writers = 0;
          for (const auto& [topic, count] : statistics) writers += count;
          o << "  Fast DDS statistics: " << statistics.size() << " topics, " << writers << " writers\n";
        }
      }
      std::cout << o.str() << std::flush;
    };

    if (json) {
      while (!wire::StopRequested() && std::chrono::steady_clock::now() - start < std::chrono::duration<double>(duration_s)) {
        bus.WaitUntil(anything, std::chrono::milliseconds(20));
        drain();
      }
      report(duration_s);
      return 0;
    }
    auto window_start = std::chrono::steady_clock::now();
    while (!wire::StopRequested()) {
      bus.WaitUntil(anything, std::chrono::milliseconds(50));
      drain();
      const double window = std::chrono::duration<double>(std::chrono::steady_clock::now() - window_start).count();
      if (window >= 1.0) {
        report(window);
        topics.clear();
        window_start = std::chrono::steady_clock::now();
      }
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "caging-monitor: " << e.what() << "\n";
    return 3;
  }
}
