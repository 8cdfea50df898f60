// caging-replay: plays a past run back on DDS, so that caging-monitor and other DDS tools can watch it as they watch
// a live mission.
//
//   caging-replay DIR [--rate R] [--wait-readers N] [--domain D] [--transport shm|udp]
//                 [--discovery-server IP:PORT] [--profiles FILE]
//
// Reads DIR/run.mcap (the recording caging-sim writes, docs/recording.md), checks all of it, then publishes it on
// the live system's topics and types: per period a RobotState per robot (caging/robot_state), a TeamMeasurement
// with those states and the object (caging/environment; without proximities or contact forces, which the recording
// does not hold: obstacles 0) and a StepStatus with the phase, alpha and task errors (caging/status), spaced as their log
// times are (divided by R: 2 plays twice as fast); an Announce as participant "replay" with the run's config
// digest first, and a StepStatus with `finished` at the end. With --wait-readers N it waits (up to 30 s) for N
// readers on each of those topics, and half a second more, before the first period, so that they see the run
// from its start: reliable, volatile topics deliver only to readers already matched.
//
// Exit code: 0 played to the end, 2 bad input (flags, a missing directory, a file that is not a run's recording;
// nothing is published), 3 a DDS failure or an interruption (no `finished` then).

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <thread>

#include "caging/recording/mcap_reader.h"
#include "caging/model/robot_model.h"
#include "caging/recording/run_playback.h"
#include "caging/recording/run_recording.h"
#include "wire.h"

namespace {

using namespace caging;
namespace rec = recording;


// The participant and role the replay announces itself as.
constexpr const char* kParticipant = "replay";
// After the readers wanted are matched on this side, how long their side of the match is given (WaitForReaders).
constexpr std::chrono::milliseconds kReaderSideMatch{500};

struct ReplayOptions {
  std::string dir;
  double rate = 1.0;
  std::uint64_t wait_readers = 0;
  caging::dds::BusOptions bus;
};

// DIR is the one argument that is neither a flag nor a flag's value. Throws UsageError.
ReplayOptions ParseFlags(int argc, char** argv) {
  std::vector<Flag> declared = wire::BusFlags();
  declared.push_back({"--rate", "R", "the recording's time R times as fast (default 1)"});
  declared.push_back({"--wait-readers", "N", "start once N readers of each topic are matched, or after 30 s "
                                             "(default 0)"});
  std::vector<std::string> value_flags;
  for (const Flag& f : declared) {
    if (!f.value.empty()) value_flags.push_back(f.name);
  }
  std::vector<char*> rest = {argv[0]};
  std::vector<std::string> positional;
  for (int k = 1; k < argc; ++k) {
    const std::string arg = argv[k];
    if (arg.rfind("--", 0) == 0) {
      rest.push_back(argv[k]);
      const bool takes_value = std::find(value_flags.begin(), value_flags.end(), arg) != value_flags.end();
      if (takes_value && k + 1 < argc) rest.push_back(argv[++k]);
    } else {
      positional.push_back(arg);
    }
  }
  const CommandLine flags("caging-replay DIR", "Plays a recorded run (DIR/run.mcap) back on DDS.",
                          static_cast<int>(rest.size()), rest.data(), declared);
  if (flags.help_asked()) {
    std::cout << flags.help();
    std::exit(0);
  }
  if (positional.size() != 1) {
    throw UsageError(positional.empty() ? "the run directory DIR is required"
                                        : "one run directory only, got '" + positional[0] + "' and '" +
                                              positional[1] + "'");
  }
  ReplayOptions o;
  o.dir = positional[0];
  o.rate = flags.GetNumber("--rate", 1.0);
  // Faster than 10000 times would put the paper scene's 6246 periods into 6 ms: no player keeps that pace.
  if (o.rate <= 0 || o.rate > 10000) {
    throw UsageError("--rate must be a number in (0, 10000] (1: as recorded, 2: twice as fast), got '" +
                     flags.Get("--rate", "") + "'");
  }
  o.wait_readers = flags.GetUint("--wait-readers", 0);
  if (o.wait_readers > 1000) throw UsageError("--wait-readers must be at most 1000");
  o.bus = wire::ReadBusOptions(flags);
  std::error_code error;
  if (flags.has("--profiles") && !std::filesystem::is_regular_file(o.bus.profiles_file, error)) {
    throw UsageError("--profiles " + o.bus.profiles_file + ": no such file");
  }
  return o;
}

// Reads DIR/run.mcap whole. Throws UsageError (DIR), McapError or RecordingError (the file).
RecordedRun Load(const std::string& dir) {
  std::error_code error;
  if (!std::filesystem::is_directory(dir, error)) {
    throw UsageError(dir + ": " + (std::filesystem::exists(dir, error) ? "not a directory" : "no such directory"));
  }
  const std::filesystem::path path = std::filesystem::path(dir) / RunRecording::kFileName;
  if (!std::filesystem::exists(path, error)) {
    throw UsageError(path.string() + ": no recording in the run directory (caging-sim writes it)");
  }
  RecordedRun run = ReadRunRecording(path.string());
  if (run.periods.empty()) throw RecordingError(path.string() + ": the recording holds no period to play");
  if (run.config.robots() > wire::kMaxRobots) {
    throw RecordingError(path.string() + ": " + std::to_string(run.config.robots()) +
                         " robots; the DDS messages carry at most " + std::to_string(wire::kMaxRobots));
  }
  return run;
}

template <typename Field>
std::vector<double> ToVector(const Field& f) {
  return std::vector<double>(f.begin(), f.end());
}

// What a robot process would have published at the start of that period: the pose, the world-frame velocity
// (qdot = R(theta) eta_B, to rounding: the recording keeps the body twist) and the torques applied over the period
// before (zero at the first).
msg::RobotState ToRobotState(const RecordedPeriod& p, const RecordedPeriod* before, int i) {
  const rec::RobotState& r = p.robots.robots(i);
  msg::RobotState m;
  m.robot_id(static_cast<std::uint32_t>(i));
  m.tick(static_cast<std::uint64_t>(p.robots.step()));
  m.q({r.pose().x(), r.pose().y(), r.pose().theta_rad()});
  const Eigen::Vector3d eta(r.body_twist().u_m_s(), r.body_twist().v_m_s(), r.body_twist().omega_rad_s());
  const Eigen::Vector3d qdot = Rotation(r.pose().theta_rad()) * eta;
  m.qdot({qdot.x(), qdot.y(), qdot.z()});
  if (before != nullptr) {
    const rec::RobotState& b = before->robots.robots(i);
    m.applied_wheel_torques({b.wheel_torques_nm(0), b.wheel_torques_nm(1), b.wheel_torques_nm(2)});
  }
  m.holding(false);  // the recording does not say whether a period was held
  m.stamp_ns(wire::NowNs());
  return m;
}

// The environment's measurement of the period as far as the recording has it: the states and the object.
msg::TeamMeasurement ToMeasurement(const RecordedPeriod& p, const std::vector<msg::RobotState>& states) {
  msg::TeamMeasurement m;
  m.tick(static_cast<std::uint64_t>(p.object.step()));
  m.replica(1);
  m.term(1);
  m.states(states);
  m.object_position({p.object.position().x(), p.object.position().y()});
  m.object_velocity({p.object.velocity().x(), p.object.velocity().y()});
  m.obstacles(0);
  m.stamp_ns(wire::NowNs());
  return m;
}

// The coordinator's account of the period, as far as the recording has it: no parking slots (not recorded) and
// coordinator id 0, which no coordinator has.
msg::StepStatus ToStatus(const RecordedPeriod& p, PhaseId next, const std::array<double, 5>& entry_times_s) {
  msg::StepStatus m;
  m.tick(static_cast<std::uint64_t>(p.phase.step()));
  m.coordinator_id(0);
  m.finished(false);
  m.phase(static_cast<std::uint8_t>(p.phase.phase()));
  m.next_phase(static_cast<std::uint8_t>(next));
  m.alpha(p.phase.alpha());
  m.phase_error(p.phase.phase_error_norm());
  for (const rec::RobotState& r : p.robots.robots()) {
    m.wrench_requested().insert(m.wrench_requested().end(),
                                {r.wrench_requested().fx_n(), r.wrench_requested().fy_n(), r.wrench_requested().mz_nm()});
    m.wheel_torques().insert(m.wheel_torques().end(), r.wheel_torques_nm().begin(), r.wheel_torques_nm().end());
  }
  const rec::TaskErrors& e = p.phase.task_errors();
  m.obstacle_margin(ToVector(e.obstacle_margin_m()));
  m.collision_margin(ToVector(e.collision_margin_m()));
  m.permissible_margin(ToVector(e.permissible_margin_m()));
  m.circle(ToVector(e.circle_error()));
  m.cooperative(ToVector(e.cooperative_error_m()));
  m.regulation(ToVector(e.regulation_error()));
  for (int k = 0; k < 5; ++k) m.entry_times_s()[k] = entry_times_s[k];
  m.held(false);
  return m;
}

class Replay {
 public:
  Replay(const RecordedRun& run, const ReplayOptions& options)
      : run_(run),
        options_(options),
        bus_(kParticipant, options.bus),
        announce_(bus_, wire::kAnnounceTopic, "announce"),
        states_(bus_, wire::kRobotStateTopic, "control"),
        measurements_(bus_, wire::kEnvironmentTopic, "control"),
        status_(bus_, wire::kStatusTopic, "status") {
    PlanPhases();
  }

  int Run() {
    wire::Announce(announce_, replication::ParticipantId{replication::Role::kReplay, 0}, run_.config.config_digest());
    if (options_.wait_readers > 0 && !WaitForReaders()) return 3;

    const auto& periods = run_.periods;
    const std::uint64_t first_ns = periods.front().log_time_ns;
    const auto start = std::chrono::steady_clock::now();
    // Absolute due times from the first period on: a late period does not delay the ones after it.
    auto due = [&](std::uint64_t log_time_ns) {
      const double wall_ns = static_cast<double>(log_time_ns - first_ns) / options_.rate;
      return start + std::chrono::nanoseconds(static_cast<std::int64_t>(std::llround(wall_ns)));
    };
    const int n = run_.config.robots();
    std::array<double, 5> entries;
    for (std::size_t k = 0; k < periods.size(); ++k) {
      if (wire::StopRequested()) {
        std::cerr << "caging-replay: interrupted at step " << periods[k].robots.step() << "\n";
        return 3;
      }
      std::this_thread::sleep_until(due(periods[k].log_time_ns));
      const RecordedPeriod* before = k > 0 ? &periods[k - 1] : nullptr;
      std::vector<msg::RobotState> states;
      for (int i = 0; i < n; ++i) {
        states.push_back(ToRobotState(periods[k], before, i));
        Count(states_.Write(states.back()));
      }
      msg::TeamMeasurement measurement = ToMeasurement(periods[k], states);
      Count(measurements_.Write(measurement));
      // Entered by now: the phases of this period and of the next (the coordinator enters a phase when it decides).
      for (int p = 0; p < 5; ++p) entries[p] = first_period_[p] <= k + 1 ? entry_times_s_[p] : -1.0;
      msg::StepStatus status = ToStatus(periods[k], NextPhase(k), entries);
      Count(status_.Write(status));
    }

    // The end, as the coordinator says it: the last period's account, the tick after it, the final phase.
    std::this_thread::sleep_until(due(run_.end_log_time_ns));
    for (int p = 0; p < 5; ++p) entries[p] = entry_times_s_[p];
    msg::StepStatus end = ToStatus(periods.back(), final_phase_, entries);
    end.tick(static_cast<std::uint64_t>(periods.back().phase.step()) + 1);
    end.phase(static_cast<std::uint8_t>(final_phase_));
    end.finished(true);
    Count(status_.Write(end));
    const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    // Let the reliable samples, the end above all, reach every matched reader before the participant goes.
    states_.AwaitAcknowledged();
    measurements_.AwaitAcknowledged();
    status_.AwaitAcknowledged();

    const double log_s = static_cast<double>(run_.end_log_time_ns - first_ns) * 1e-9;
    std::fprintf(stderr,
                 "caging-replay: played %zu periods (%.3f s of log time) in %.3f s: rate %.3f (asked %g); "
                 "final phase %s\n",
                 periods.size(), log_s, wall_s, wall_s > 0 ? log_s / wall_s : 0.0, options_.rate,
                 PhaseName(final_phase_));
    if (failed_writes_ > 0) {
      std::fprintf(stderr, "caging-replay: %ld writes failed\n", failed_writes_);
      return 3;
    }
    return 0;
  }

 private:
  void Count(bool written) { failed_writes_ += written ? 0 : 1; }

  bool WaitForReaders() {
    const long want = static_cast<long>(options_.wait_readers);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (states_.matched() < want || measurements_.matched() < want || status_.matched() < want) {
      if (wire::StopRequested()) return false;
      if (std::chrono::steady_clock::now() > deadline) {
        std::fprintf(stderr, "caging-replay: %ld readers wanted, after 30 s matched: robot_state %d, environment %d, "
                     "status %d; playing anyway\n", want, states_.matched(), measurements_.matched(), status_.matched());
        return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    // A writer counts a reader matched once it has the reader's discovery data; the reader takes the writer's
    // samples only once it has the writer's, which comes in another message, and a volatile reader skips what came
    // before (seen: a reader matched on this side lost the first period). Half a second covers that on a busy host.
    std::this_thread::sleep_for(kReaderSideMatch);
    return true;
  }

  // The phase entry times (the first period in each phase; done from its transition) and the final phase.
  void PlanPhases() {
    entry_times_s_.fill(-1.0);
    first_period_.fill(run_.periods.size() + 1);
    for (std::size_t k = 0; k < run_.periods.size(); ++k) {
      const int p = run_.periods[k].phase.phase();
      if (first_period_[p] > k) {
        first_period_[p] = k;
        entry_times_s_[p] = run_.periods[k].phase.time_s();
      }
    }
    final_phase_ = static_cast<PhaseId>(run_.periods.back().phase.phase());
    if (!run_.transitions.empty() && run_.transitions.back().to() == rec::PHASE_DONE) {
      final_phase_ = PhaseId::kDone;
      first_period_[4] = run_.periods.size() - 1;  // decided by the last period
      entry_times_s_[4] = run_.transitions.back().time_s();
    }
  }

  PhaseId NextPhase(std::size_t k) const {
    if (k + 1 < run_.periods.size()) return static_cast<PhaseId>(run_.periods[k + 1].phase.phase());
    return final_phase_;
  }

  const RecordedRun& run_;
  const ReplayOptions& options_;
  caging::dds::Bus bus_;
  caging::dds::Writer<msg::AnnouncePubSubType> announce_;
  caging::dds::Writer<msg::RobotStatePubSubType> states_;
  caging::dds::Writer<msg::TeamMeasurementPubSubType> measurements_;
  caging::dds::Writer<msg::StepStatusPubSubType> status_;
  std::array<double, 5> entry_times_s_{};
  std::array<std::size_t, 5> first_period_{};
  PhaseId final_phase_ = PhaseId::kDone;
  long failed_writes_ = 0;
};

}  // namespace

int main(int argc, char** argv) {
  wire::InstallStopSignals();
  ReplayOptions options;
  RecordedRun run;
  try {
    options = ParseFlags(argc, argv);
    run = Load(options.dir);
  } catch (const UsageError& e) {
    std::cerr << "caging-replay: " << e.what() << " (caging-replay --help lists the flags)\n";
    return 2;
  } catch (const McapError& e) {
    std::cerr << "caging-replay: " << e.what() << "\n";
    return 2;
  } catch (const RecordingError& e) {
    std::cerr << "caging-replay: " << e.what() << "\n";
    return 2;
  }
  for (const std::string& note : run.notes) std::cerr << "caging-replay: note: " << note << "\n";
  if (!run.summary) {
    std::cerr << "caging-replay: " << run.path << " has no /summary (its writer was killed): playing its "
              << run.periods.size() << " whole periods\n";
  }
  std::fprintf(stderr, "caging-replay: %s: scene %s, %d robots, %zu periods, digest %016llx, at rate %g on domain %d\n",
               run.path.c_str(), run.config.scene_name().c_str(), run.config.robots(), run.periods.size(),
               static_cast<unsigned long long>(run.config.config_digest()), options.rate, options.bus.domain);
  try {
    Replay replay(run, options);
    return replay.Run();
  } catch (const std::exception& e) {
    std::cerr << "caging-replay: " << e.what() << "\n";
    return 3;
  }
}
