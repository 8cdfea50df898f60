// The team samples on the wire (services/wire/messages.h): what the environment measures comes out of the message as
// it went in (the robots' states, the object, every robot's part where that robot takes it), and a sample that
// cannot be used says why. The faults a user injects, as they are spelt and recorded. And the process's hold on
// the host's idle CPUs, and what it reads of the kernel's memory monitor.
#include <gtest/gtest.h>
#include <sched.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdint>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "busy_loop.h"
#include "caging/recording/run_recording.h"
#include "faults.h"
#include "wire.h"

namespace caging {
namespace {

// Three robots, two obstacles: every number distinct, robot 1's second obstacle a flat face.
ProximityTable SomeProximities() {
  ProximityTable table;
  table.Resize(3, 2);
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 2; ++k) {
      Proximity& p = table.at(i, k);
      p.distance_m = 0.1 * i + 0.01 * k;
      p.nearest_point = Eigen::Vector2d(i + 0.5, k - 0.25);
      p.normal = Eigen::Vector2d(std::cos(i + k), std::sin(i + k));
      p.radius_of_curvature_m = 0.3 + i + k;
    }
  }
  table.at(1, 1).radius_of_curvature_m = std::numeric_limits<double>::infinity();
  return table;
}

Eigen::VectorXd SomeContactForces() {
  Eigen::VectorXd f(9);
  f << 1, 2, 0, 3, 4, 0, 5, 6, 0;
  return f;
}

// Robot i's state of tick `first_tick + i`.
std::vector<msg::RobotState> SomeStates(std::uint64_t first_tick) {
  TeamState team(3);
  for (int k = 0; k < 9; ++k) {
    team.q(k) = 0.5 * k;
    team.qdot(k) = -0.25 * k;
  }
  std::vector<msg::RobotState> states;
  for (int i = 0; i < 3; ++i) states.push_back(wire::ToMessage(i, first_tick + i, team, Eigen::Vector3d(i, 1, 2), wire::NowNs()));
  return states;
}

const ObjectState kSomeObject{Eigen::Vector2d(1.5, -2.5), Eigen::Vector2d(0.25, 0.125)};

msg::TeamMeasurement SomeMeasurement() {
  return wire::ToMessage(7, SomeStates(10), kSomeObject, SomeProximities(), SomeContactForces(), 3, 2, wire::NowNs());
}

TEST(TeamMeasurement, TheStatesTheObjectAndEveryRobotsProximitiesAndContactForceComeBackAsTheyWent) {
  const ProximityTable sent = SomeProximities();
  const msg::TeamMeasurement m = SomeMeasurement();
  ASSERT_EQ(wire::WhatIsWrong(m, 3, 2), nullptr);
  EXPECT_EQ(m.tick(), 7u);
  EXPECT_EQ(m.replica(), 3u);
  EXPECT_EQ(m.term(), 2u);
  ASSERT_EQ(m.states().size(), 3u);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(m.states()[i].tick(), 10u + i) << i;
  TeamState team(3);
  for (const msg::RobotState& s : m.states()) wire::FromMessage(s, &team);
  for (int k = 0; k < 9; ++k) {
    EXPECT_EQ(team.q(k), 0.5 * k) << k;
    EXPECT_EQ(team.qdot(k), -0.25 * k) << k;
  }
  EXPECT_EQ(m.states()[2].applied_wheel_torques()[0], 2.0);
  EXPECT_EQ(wire::ObjectOf(m).position, kSomeObject.position);
  EXPECT_EQ(wire::ObjectOf(m).velocity, kSomeObject.velocity);
  ProximityTable got;
  got.Resize(3, 2);
  Eigen::VectorXd contact = Eigen::VectorXd::Constant(9, 99.0);
  wire::FromMessage(m, &got, &contact);
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 2; ++k) {
      EXPECT_EQ(got.at(i, k).distance_m, sent.at(i, k).distance_m) << i << "," << k;
      EXPECT_EQ(got.at(i, k).nearest_point, sent.at(i, k).nearest_point) << i << "," << k;
      EXPECT_EQ(got.at(i, k).normal, sent.at(i, k).normal) << i << "," << k;
      EXPECT_EQ(got.at(i, k).radius_of_curvature_m, sent.at(i, k).radius_of_curvature_m) << i << "," << k;
    }
  }
  EXPECT_EQ(contact, SomeContactForces());
  EXPECT_EQ(wire::ContactForceOn(m, 2), Eigen::Vector2d(5, 6));
}

TEST(TeamMeasurement, ASampleForAnotherTeamOrWithANumberNotFiniteIsRefusedSayingWhy) {
  const msg::TeamMeasurement good = SomeMeasurement();
  EXPECT_STREQ(wire::WhatIsWrong(good, 4, 2), "for a team of another size");
  EXPECT_STREQ(wire::WhatIsWrong(good, 3, 3), "for a team of another size");
  msg::TeamMeasurement short_states = good;
  short_states.states().pop_back();
  EXPECT_STREQ(wire::WhatIsWrong(short_states, 3, 2), "for a team of another size");
  msg::TeamMeasurement swapped = good;
  std::swap(swapped.states()[0], swapped.states()[1]);
  EXPECT_STREQ(wire::WhatIsWrong(swapped, 3, 2), "robot states out of order");
  msg::TeamMeasurement nan_state = good;
  nan_state.states()[1].qdot()[2] = std::nan("");
  EXPECT_STREQ(wire::WhatIsWrong(nan_state, 3, 2), "not finite");
  msg::TeamMeasurement infinite_object = good;
  infinite_object.object_velocity()[0] = std::numeric_limits<double>::infinity();
  EXPECT_STREQ(wire::WhatIsWrong(infinite_object, 3, 2), "not finite");
  msg::TeamMeasurement nan_normal = good;
  nan_normal.proximities()[5].normal()[1] = std::nan("");
  EXPECT_STREQ(wire::WhatIsWrong(nan_normal, 3, 2), "not finite");
  msg::TeamMeasurement infinite_force = good;
  infinite_force.contact_force()[3] = std::numeric_limits<double>::infinity();
  EXPECT_STREQ(wire::WhatIsWrong(infinite_force, 3, 2), "not finite");
}

// The command passes on the world a robot's dynamics needs from the measurement it was computed from.
TEST(TeamCommand, CarriesTheMeasuredObjectAndContactForcesAsTheyWere) {
  const Eigen::VectorXd forces = SomeContactForces();
  msg::TeamCommand c;
  wire::SetWorld(kSomeObject, forces, &c);
  ASSERT_EQ(c.contact_force().size(), 6u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(wire::ContactForceOn(c, i), Eigen::Vector2d(forces.segment<2>(3 * i))) << i;
    EXPECT_EQ(wire::ContactForceOn(c, i), wire::ContactForceOn(SomeMeasurement(), i)) << i;
  }
  EXPECT_EQ(wire::ObjectOf(c).position, kSomeObject.position);
  EXPECT_EQ(wire::ObjectOf(c).velocity, kSomeObject.velocity);
}

TEST(TeamCommand, ACommandForAnotherTeamOrWithANumberNotFiniteIsRefusedSayingWhy) {
  msg::TeamCommand c;
  c.wheel_torques(std::vector<double>(6, 0.5));
  c.state_stamps_ns({1, 2});
  wire::SetWorld(kSomeObject, Eigen::VectorXd::Constant(6, 1.5), &c);
  const msg::TeamCommand good = c;
  EXPECT_EQ(wire::WhatIsWrong(c, 2), nullptr);
  EXPECT_STREQ(wire::WhatIsWrong(c, 3), "for a team of another size");
  c.state_stamps_ns({1});
  EXPECT_STREQ(wire::WhatIsWrong(c, 2), "for a team of another size");
  c = good;
  c.contact_force().pop_back();
  EXPECT_STREQ(wire::WhatIsWrong(c, 2), "for a team of another size");
  c = good;
  c.wheel_torques()[4] = -std::numeric_limits<double>::infinity();  // robot 1's, the other robot's for robot 0
  EXPECT_STREQ(wire::WhatIsWrong(c, 2), "not finite");
  c = good;
  c.contact_force()[3] = std::nan("");
  EXPECT_STREQ(wire::WhatIsWrong(c, 2), "not finite");
  c = good;
  c.object_position()[1] = std::numeric_limits<double>::infinity();
  EXPECT_STREQ(wire::WhatIsWrong(c, 2), "not finite");
}

// A standby environment replica takes the leader's object from the leader's measurement of the period it is in
// only, told by the robots' states it was made from, and on taking over advances the leader's newest over the
// periods since.
TEST(PeriodsBefore, CountsThePeriodsFromTheStatesAMeasurementWasMadeFromToTheNewest) {
  constexpr double kDt = 0.01;
  const auto states_of_period = [](int period) {
    std::vector<msg::RobotState> states = SomeStates(10 + period);
    for (int i = 0; i < 3; ++i) states[i].stamp_ns(5'000'000'000ULL + period * 10'000'000ULL + 20'000 * i);  // jitter
    return states;
  };
  const auto measured_from = [](const std::vector<msg::RobotState>& states) {
    return wire::ToMessage(7, states, kSomeObject, SomeProximities(), SomeContactForces(), 1, 1, wire::NowNs());
  };
  const std::vector<msg::RobotState> now = states_of_period(5);
  const std::vector<bool> all = {true, true, true};
  EXPECT_EQ(wire::PeriodsBefore(measured_from(now), now, all, kDt), 0);
  EXPECT_EQ(wire::PeriodsBefore(measured_from(states_of_period(4)), now, all, kDt), 1);  // the period before's
  EXPECT_EQ(wire::PeriodsBefore(measured_from(states_of_period(2)), now, all, kDt), 3);
  // The leader measured before robot 2's state came to it: the others' make it this period's.
  std::vector<msg::RobotState> one_late = now;
  one_late[2] = states_of_period(4)[2];
  EXPECT_EQ(wire::PeriodsBefore(measured_from(one_late), now, all, kDt), 0);
  // Robot 0 silent (killed): its state is the same in both, and tells nothing.
  std::vector<msg::RobotState> silent_before = states_of_period(4), silent_now = now;
  silent_before[0] = silent_now[0] = states_of_period(1)[0];
  EXPECT_EQ(wire::PeriodsBefore(measured_from(silent_before), silent_now, {false, true, true}, kDt), 1);
  EXPECT_EQ(wire::PeriodsBefore(measured_from(silent_now), silent_now, {false, true, true}, kDt), 0);
  // Nobody reported in this period: nothing to tell the periods apart by.
  EXPECT_EQ(wire::PeriodsBefore(measured_from(states_of_period(4)), now, {false, false, false}, kDt), std::nullopt);
}

TEST(StepStatus, CarriesTheCoordinatorsIdAndTerm) {
  StepRecord record;
  const msg::StepStatus s = wire::ToStatus(12, {3, 2}, record, PhaseId::kGrip, MissionOutcome{});
  EXPECT_EQ(s.tick(), 12u);
  EXPECT_EQ(s.coordinator_id(), 2u);
  EXPECT_EQ(s.coordinator_term(), 3u);
  EXPECT_EQ(wire::LeadOf(s).term, 3u);
  EXPECT_EQ(wire::LeadOf(s).member, 2u);
}

// What a standby takes over from: the period's step and phase, and apart from them the phase decided there, which
// the standby enters when it closes the period.
TEST(StepStatus, CarriesThePeriodsPhaseAndTheDecisionDrawnThere) {
  StepRecord record;
  record.phase = PhaseId::kManipulation;
  MissionOutcome outcome;
  outcome.steps = 12;
  outcome.phase = PhaseId::kManipulation;
  outcome.entry_times_s = {0.0, 0.03, 0.07, std::nullopt, std::nullopt};
  outcome.parking_slots = {2, 0, 1};
  const msg::StepStatus s = wire::ToStatus(12, {1, 1}, record, PhaseId::kWaiting, outcome);
  EXPECT_EQ(static_cast<PhaseId>(s.next_phase()), PhaseId::kWaiting);
  const MissionOutcome back = wire::OutcomeFromStatus(s, AgentKind::kFsm, 4, 0.01);
  EXPECT_EQ(back.steps, 12);
  EXPECT_DOUBLE_EQ(back.time_s, 0.12);
  EXPECT_EQ(back.phase, PhaseId::kManipulation) << "the phase the period ran, not the one decided there";
  EXPECT_EQ(back.entry_times_s, outcome.entry_times_s);
  EXPECT_EQ(back.parking_slots, outcome.parking_slots);
}

// Every kind of fault is spelt one way, read back as itself from --fault, and kept in a recording as a kind of its
// own (a kind the recording has no name for would be kept as unspecified).
TEST(ParticipantFault, EveryKindIsReadFromItsNameAndRecordedAsAKindOfItsOwn) {
  const std::vector<ParticipantFault> kinds = {ParticipantFault::kKill,  ParticipantFault::kFreeze,
                                               ParticipantFault::kDelay, ParticipantFault::kDrop,
                                               ParticipantFault::kStale, ParticipantFault::kSpin,
                                               ParticipantFault::kCrash, ParticipantFault::kSpurious};
  std::set<std::string> names;
  std::set<int> recorded;
  for (const ParticipantFault kind : kinds) {
    const std::string name = ParticipantFaultName(kind);
    EXPECT_EQ(ParticipantFaultNamed(name), kind) << name;
    names.insert(name);
    FaultReport report;
    report.kind = kind;
    const int as_recorded = ToFaultEvent(report, 1).kind();
    EXPECT_NE(as_recorded, recording::FaultEvent::KIND_UNSPECIFIED) << name;
    recorded.insert(as_recorded);
  }
  EXPECT_EQ(names.size(), kinds.size());
  EXPECT_EQ(recorded.size(), kinds.size());
  EXPECT_FALSE(ParticipantFaultNamed("explode"));

  const std::vector<std::pair<std::string, ParticipantFault>> specs = {
      {"kill:robot-1@30", ParticipantFault::kKill},           {"freeze:environment@25+2", ParticipantFault::kFreeze},
      {"delay:robot-2@20+5=0.03", ParticipantFault::kDelay},  {"drop:robot-0@20+10=0.5", ParticipantFault::kDrop},
      {"stale:robot-0@20+3", ParticipantFault::kStale},       {"spin:coordinator@30+5", ParticipantFault::kSpin}};
  for (const auto& [text, kind] : specs) {
    const wire::FaultSpec spec = wire::ParseFaultSpec(text, 3, false);
    EXPECT_EQ(spec.kind, kind) << text;
    EXPECT_EQ(wire::ToCommand(spec, spec.participant, 1).kind().to_string(), ParticipantFaultName(kind)) << text;
  }
  EXPECT_THROW(wire::ParseFaultSpec("crash:robot-1@30", 3, false), UsageError) << "nobody injects a crash";
}

// A fault names a participant of the launch: robot-K of the scene, the first environment and coordinator, and with
// --standby the second of each. Anything else is refused, naming the spec and what is wrong.
TEST(FaultSpec, NamesAParticipantOfTheLaunchOrIsRefusedSayingWhy) {
  EXPECT_EQ(wire::ParseFaultSpec("stale:robot-2@3+1", 3, false).robot, 2);
  EXPECT_EQ(wire::ParseFaultSpec("kill:environment@3", 3, false).robot, -1);
  EXPECT_EQ(wire::ParseFaultSpec("kill:coordinator-2@3", 3, true).participant, "coordinator-2");
  const auto refused = [](const std::string& text, bool standby) {
    try {
      wire::ParseFaultSpec(text, 3, standby);
    } catch (const UsageError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  for (const auto& [text, standby, why] : std::vector<std::tuple<std::string, bool, std::string>>{
           {"kill:robot-3@3", false, "--fault kill:robot-3@3: the scene has robots robot-0..robot-2"},
           {"kill:robot-01@3", false, "unknown participant 'robot-01'"},
           {"kill:robot-x@3", false, "unknown participant 'robot-x'"},
           {"kill:coordinator-2@3", false, "there is no coordinator-2 without --standby"},
           {"kill:environment-2@3", false, "there is no environment-2 without --standby"},
           {"kill:coordinator-3@3", true, "unknown participant 'coordinator-3'"},
           {"kill:environment-1@3", true, "unknown participant 'environment-1'"},
           {"kill:recorder@3", true, "unknown participant 'recorder'"},
           {"drop:environment@3+1=0.5", false, "drop names the robot whose states are faulted"},
           {"drop:robots@3+1=0.5", false, "drop names one robot, robot-K"},
           {"spurious:robot-0@3+1=0.5,sigma_xy=1,sigma_theta=1", false, "spurious readings are caging-experiment's"},
           {"delay:robot-0@3+1", false, "--fault: fault 'delay:robot-0@3+1': delay needs =SECONDS > 0"}}) {
    EXPECT_NE(refused(text, standby).find(why), std::string::npos) << text << ": " << refused(text, standby);
  }
}

TEST(MissionCpuTime, CountsTheCpuUsedFromStartToStopAndNothingAfter) {
  wire::MissionCpuTime cpu;
  EXPECT_EQ(cpu.seconds(), 0.0) << "not started";
  // Spins until this process has used `seconds` of CPU: on a host busy with other tests a spin timed on the wall
  // clock got only part of a CPU (26 ms of CPU in 50 ms once).
  auto spin = [](double seconds) {
    auto cpu_s = [] {
      timespec now{};
      clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &now);
      return static_cast<double>(now.tv_sec) + 1e-9 * static_cast<double>(now.tv_nsec);
    };
    const double until = cpu_s() + seconds;
    while (cpu_s() < until) {
    }
  };
  spin(0.02);  // before the start: not counted
  cpu.Start();
  spin(0.05);
  cpu.Stop();
  const double counted = cpu.seconds();
  EXPECT_GE(counted, 0.05);
  EXPECT_LT(counted, 0.1);  // the spinner is this process's only thread at work
  spin(0.03);
  EXPECT_EQ(cpu.seconds(), counted) << "stopped";
  cpu.Start();
  EXPECT_EQ(cpu.seconds(), counted) << "a second start does nothing";
}

// The host's CPU latency target in microseconds, as the kernel's PM QoS reports it (a native int32), or nothing
// where this process may not read it.
std::optional<std::int32_t> CpuLatencyTargetUs() {
  std::ifstream in("/dev/cpu_dma_latency", std::ios::binary);
  std::int32_t target = 0;
  if (!in.read(reinterpret_cast<char*>(&target), sizeof target)) return std::nullopt;
  return target;
}

// Where the kernel idles its CPUs by the latency request (it has a cpuidle driver), the request is held at 0 us
// while the holder lives and dropped after; where it has none, nothing is asked, as the request would change nothing.
TEST(IdleCpuPolling, HoldsTheHostsCpuLatencyTargetAtZeroWhileItLivesAndDropsItAfter) {
  const std::optional<std::int32_t> before = CpuLatencyTargetUs();
  if (!before) GTEST_SKIP() << "/dev/cpu_dma_latency cannot be read by this process (not root)";
  if (*before == 0) GTEST_SKIP() << "another process holds the idle CPUs polling: its release could not be told";
  const bool idles_by_request = wire::CpuIdleDriver() != "none";
  {
    const wire::IdleCpuPolling polling("test");
    EXPECT_EQ(polling.held(), idles_by_request);
    EXPECT_EQ(CpuLatencyTargetUs(), idles_by_request ? 0 : *before);
  }
  EXPECT_EQ(CpuLatencyTargetUs(), before);
}

TEST(CpuIdleDriver, IsTheDriversNameOrNothingWhereTheFileCannotBeRead) {
  const std::filesystem::path file =
      std::filesystem::temp_directory_path() / ("caging_cpuidle_" + std::to_string(getpid()));
  std::ofstream(file) << "haltpoll\n";
  EXPECT_EQ(wire::CpuIdleDriver(file.string()), "haltpoll");
  std::ofstream(file) << "";
  EXPECT_EQ(wire::CpuIdleDriver(file.string()), "");
  std::filesystem::remove(file);
  EXPECT_EQ(wire::CpuIdleDriver(file.string()), "") << "no such file";
}

// A DAMON admin tree as the kernel lays it out: kdamonds/K/state, kdamonds/K/contexts/C/monitoring_attrs/intervals.
class DamonTree {
 public:
  DamonTree() : root_(std::filesystem::temp_directory_path() / ("caging_damon_" + std::to_string(getpid()))) {
    std::filesystem::remove_all(root_);
  }
  ~DamonTree() { std::filesystem::remove_all(root_); }
  void Kdamond(int k, const std::string& state, const std::vector<long long>& context_sample_us) {
    const std::filesystem::path kdamond = root_ / "kdamonds" / std::to_string(k);
    std::filesystem::create_directories(kdamond / "contexts");
    std::ofstream(kdamond / "state") << state << "\n";
    for (size_t c = 0; c < context_sample_us.size(); ++c) {
      const std::filesystem::path intervals =
          kdamond / "contexts" / std::to_string(c) / "monitoring_attrs" / "intervals";
      std::filesystem::create_directories(intervals);
      std::ofstream(intervals / "sample_us") << context_sample_us[c] << "\n";
    }
  }
  std::string path() const { return root_.string(); }

 private:
  std::filesystem::path root_;
};

TEST(DamonSampleInterval, IsTheShortestOfTheMonitorsThatRun) {
  DamonTree tree;
  EXPECT_EQ(wire::DamonSampleIntervalUs(tree.path()), 0) << "no admin tree: no monitor";
  tree.Kdamond(0, "off", {5000});
  EXPECT_EQ(wire::DamonSampleIntervalUs(tree.path()), 0) << "one that is off samples nothing";
  tree.Kdamond(1, "on", {500000, 200000});
  EXPECT_EQ(wire::DamonSampleIntervalUs(tree.path()), 200000);
  tree.Kdamond(2, "on", {});
  EXPECT_EQ(wire::DamonSampleIntervalUs(tree.path()), 200000) << "one without a context samples nothing";
}

// Where this host's kernel runs a monitor, its default tree is read: an interval no longer than the first
// context's.
TEST(DamonSampleInterval, ReadsThisHostsKernelWhereAMonitorRuns) {
  std::ifstream state("/sys/kernel/mm/damon/admin/kdamonds/0/state");
  std::ifstream interval("/sys/kernel/mm/damon/admin/kdamonds/0/contexts/0/monitoring_attrs/intervals/sample_us");
  std::string said;
  long long first = 0;
  if (!(state >> said) || said != "on" || !(interval >> first)) {
    GTEST_SKIP() << "no DAMON monitor runs on this host (kdamonds/0 not on)";
  }
  const long long sample_us = wire::DamonSampleIntervalUs();
  EXPECT_GT(sample_us, 0);
  EXPECT_LE(sample_us, first);
}

// A process that runs at a realtime priority (as wire::EnterScheduling puts it) and never blocks is ended by the
// kernel after 0.2 s of it (RLIMIT_RTTIME), saying so: here a child that would spin for 3 s.
TEST(RunawayLimit, AProcessAtARealtimePriorityThatNeverBlocksIsEndedSayingWhy) {
  constexpr int kRefused = 77;
  int err[2];
  ASSERT_EQ(pipe(err), 0);
  const auto start = std::chrono::steady_clock::now();
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    dup2(err[1], STDERR_FILENO);
    close(err[0]);
    const rlimit no_core{0, 0};
    setrlimit(RLIMIT_CORE, &no_core);
    wire::ServiceOptions options;
    options.realtime_priority = 1;
    wire::EnterScheduling(wire::Mode::kRealtime, options, "spinner");
    if (sched_getscheduler(0) != SCHED_RR) _exit(kRefused);
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(3);
    while (std::chrono::steady_clock::now() < until) {
    }
    _exit(0);
  }
  close(err[1]);
  std::string said;
  char buffer[512];
  for (ssize_t n; (n = read(err[0], buffer, sizeof buffer)) > 0;) said.append(buffer, static_cast<size_t>(n));
  close(err[0]);
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  const double lived_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (WIFEXITED(status) && WEXITSTATUS(status) == kRefused) GTEST_SKIP() << "SCHED_RR refused: " << said;
  ASSERT_TRUE(WIFSIGNALED(status)) << "the spinner was not ended: " << said;
  EXPECT_EQ(WTERMSIG(status), SIGXCPU);
  EXPECT_GE(lived_s, 0.19);
  EXPECT_LT(lived_s, 1.0);
  EXPECT_NE(said.find("spinner: ran 0.2 s at a realtime priority without blocking (RLIMIT_RTTIME): a runaway, ended"),
            std::string::npos)
      << said;
}

// The launcher's recorder enters it before its participant is made, for Fast DDS's threads to follow; a thread
// started before keeps what it had. In a child, so that this process's scheduling stays as it was.
TEST(ObserverScheduling, TheThreadAndThoseItStartsRunOnSchedBatchAtTheObserversNiceButNotOneStartedBefore) {
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    struct Scheduling {
      int policy = -1;
      int nice = -100;
      bool operator==(const Scheduling& o) const { return policy == o.policy && nice == o.nice; }
    };
    auto here = [] {
      errno = 0;
      const int nice = getpriority(PRIO_PROCESS, 0);  // this thread's
      return Scheduling{sched_getscheduler(0), errno == 0 ? nice : -100};
    };
    const Scheduling at_start = here();
    Scheduling started_before, started_after;
    bool go = false;
    std::mutex mutex;
    std::condition_variable changed;
    std::thread before([&] {
      std::unique_lock<std::mutex> lock(mutex);
      changed.wait(lock, [&] { return go; });
      started_before = here();
    });
    wire::EnterObserverScheduling("test");
    std::thread([&] { started_after = here(); }).join();
    {
      std::lock_guard<std::mutex> lock(mutex);
      go = true;
    }
    changed.notify_one();
    before.join();
    const Scheduling observer{SCHED_BATCH, wire::kObserverNice};
    _exit(here() == observer && started_after == observer && started_before == at_start ? 0 : 1);
  }
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
}

// A real busy loop pinned to one CPU: a batch thread woken there waits for the loop's time slice to end, most of
// the window. Another test running beside this one can only add to it (a realtime one spinning there too: the
// next test). A CPU this process may not use is not reported.
TEST(BatchWaitShares, ABatchThreadWokenOnACpuThatABusyLoopHoldsWaitsMostOfTheTime) {
  const std::vector<int> allowed = wire::AllowedCpus();
  ASSERT_FALSE(allowed.empty());
  const int cpu = allowed.back();
  const pid_t loop = caging::testing::StartBusyLoop(cpu);
  ASSERT_GE(loop, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // spinning by then
  const std::map<int, double> shares = wire::BatchWaitShares({cpu, CPU_SETSIZE - 1}, std::chrono::milliseconds(200));
  kill(loop, SIGKILL);
  waitpid(loop, nullptr, 0);
  ASSERT_EQ(shares.count(cpu), 1u);
  EXPECT_GT(shares.at(cpu), 0.5);
  EXPECT_LT(shares.at(cpu), 1.0);
  EXPECT_EQ(shares.count(CPU_SETSIZE - 1), 0u) << "no such CPU";
}

// A realtime process spinning on the CPU before the probe starts holds it longer than the window: the probe moved
// there waits all that time to run, and that is waited too (it once counted only the wake-ups after, none here,
// and called such a CPU free).
TEST(BatchWaitShares, ACpuARealtimeProcessHoldsFromBeforeTheStartIsWaitedForFromTheStart) {
  const std::vector<int> allowed = wire::AllowedCpus();
  if (allowed.size() < 2) GTEST_SKIP() << "one CPU: the spinner would hold this test up too";
  const int cpu = allowed.back();
  constexpr std::chrono::milliseconds kSpin{300}, kWindow{100};
  const pid_t spinner = caging::testing::StartBusyLoop(cpu, SCHED_FIFO, 1, kSpin);
  ASSERT_GE(spinner, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // spinning by then
  int status = 0;
  if (waitpid(spinner, &status, WNOHANG) == spinner) {
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << "the spinner ended early";
    GTEST_SKIP() << "SCHED_FIFO refused";
  }
  const std::map<int, double> shares = wire::BatchWaitShares({cpu}, kWindow);
  ASSERT_EQ(waitpid(spinner, &status, 0), spinner);
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_EQ(WEXITSTATUS(status), 0);
  ASSERT_EQ(shares.count(cpu), 1u);
  EXPECT_GT(shares.at(cpu), 0.8);
  EXPECT_LT(shares.at(cpu), 1.0);
}

}  // namespace
}  // namespace caging
