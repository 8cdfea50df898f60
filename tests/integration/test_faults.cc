// Faults injected into real distributed missions: processes killed with SIGKILL, frozen with SIGSTOP, delayed by
// their fault hook, while the mission is in its manipulation phase. The missions run the default scene with its
// robots started around the object and its goal 8 m on (FaultScene: manipulation from 6.8 s to 23.5 s with the
// FSM, seed 1, done at 28.3 s, where the scene as shipped takes 73 s), and the faults come 3.2 s into the
// manipulation phase (kFaultAt). Each test on a domain
// id of its own; each mission is seeded; nothing may be left behind. The missions run on the default transport,
// shared memory, except the delayed one, which runs over UDP as across hosts.
//
// The missions whose verdict is read run the FSM. The published DTMC fails about one mission in four on its own
// (docs/results.md: it leaves the manipulation phase before the object is at its goal), and a fault shifts the
// mission against the chain's seeded draws, so with the DTMC a run would sample that failure rate, not the fault's
// effect. The FSM's transitions follow the measured errors only.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include "caging/model/caging.h"
#include "caging/io/config.h"
#include "processes.h"
#include "wire.h"

namespace caging::testing {
namespace {

constexpr double kPeriod = 0.01;             // the default scene's dt
constexpr double kDetectionBound = 5 * kPeriod + 1e-9;
constexpr double kFaultAt = 10;              // s of mission time: 3.2 s into the manipulation phase

// A fault spec's time, `after` seconds past kFaultAt, as the launcher reads it ("10.05").
std::string At(double after = 0) {
  std::ostringstream text;
  text << kFaultAt + after;
  return text.str();
}

// The scene of the missions, into dir (kShortMission).
fs::path FaultScene(const fs::path& dir) { return EditedScene(dir, kShortMission); }

struct Fault {
  std::string kind, participant;
  double injected_s = 0;
  std::optional<double> detected_s, recovered_s;
};

std::optional<double> Time(const std::string& text) {
  if (text == "null") return std::nullopt;
  return std::stod(text);
}

// The faults summary.json lists, in order.
std::vector<Fault> Faults(const std::string& summary) {
  std::vector<Fault> faults;
  const std::regex entry(
      "\\{\"kind\": \"([a-z]+)\", \"participant\": \"([a-z0-9-]+)\", \"detail\": \"[^\"]*\", \"injected_s\": "
      "([-0-9.e+]+), \"detected_s\": ([-0-9.e+]+|null), \"recovered_s\": ([-0-9.e+]+|null)\\}");
  for (auto it = std::sregex_iterator(summary.begin(), summary.end(), entry); it != std::sregex_iterator(); ++it) {
    const std::smatch& m = *it;
    faults.push_back({m[1], m[2], std::stod(m[3]), Time(m[4]), Time(m[5])});
  }
  return faults;
}

// One column of steps.csv, as numbers.
std::vector<double> Column(const std::string& csv, const std::string& name) {
  std::istringstream in(csv);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> header;
  std::stringstream h(line);
  for (std::string cell; std::getline(h, cell, ',');) header.push_back(cell);
  const size_t column = std::find(header.begin(), header.end(), name) - header.begin();
  EXPECT_LT(column, header.size()) << "no column " << name;
  std::vector<double> values;
  while (std::getline(in, line)) {
    std::stringstream row(line);
    std::string cell;
    for (size_t k = 0; k <= column && std::getline(row, cell, ','); ++k) {
    }
    values.push_back(cell.empty() ? std::nan("") : std::stod(cell));
  }
  return values;
}

struct MissionRun {
  int code = -1;
  std::string summary, steps, output;
  fs::path out;
};

// caging-launch in realtime mode with the given extra flags, as a user runs it; and what it left once it and
// whatever `after_exit` stops (a Discovery Server, which holds the shared-memory ports of its clients) are gone.
// The command line of a seeded realtime mission of `config` into `out`, with the given extra flags.
std::vector<std::string> RealtimeMission(const fs::path& config, const fs::path& out, int domain,
                                         const std::string& agent, const std::vector<std::string>& extra) {
  std::vector<std::string> args = {Bin("caging-launch"), "--config", config.string(), "--out", out.string(),
                                   "--domain", std::to_string(domain), "--mode", "realtime", "--seed", "1",
                                   "--agent", agent, "--quiet"};
  args.insert(args.end(), extra.begin(), extra.end());
  return args;
}

MissionRun Launch(int domain, const std::string& name, const std::vector<std::string>& extra,
                  const std::string& agent = "fsm", const std::function<void()>& after_exit = nullptr) {
  const std::set<std::string> shm_before = SharedMemoryFiles();
  const fs::path dir = ScratchDirectory(name);
  Process launch = Start(RealtimeMission(FaultScene(dir), dir / "out", domain, agent, extra), dir / "launch.out");
  MissionRun run;
  run.code = launch.WaitFor(std::chrono::seconds(200));
  run.out = dir / "out";
  run.summary = ReadFile(run.out / "summary.json");
  run.steps = ReadFile(run.out / "steps.csv");
  run.output = ReadFile(dir / "launch.out");
  if (after_exit) after_exit();
  EXPECT_TRUE(ProcessesOnDomain(domain).empty()) << "a process of the mission is still running";
  EXPECT_EQ(SharedMemoryFilesAddedSince(shm_before), std::set<std::string>{}) << "shared-memory files left behind";
  return run;
}

// The ticks at which the coordinator's log says it started holding with `who` missing ("holding at tick N:
// missing robot-0 environment").
std::vector<long> HoldsFor(const std::string& coordinator_log, const std::string& who) {
  std::vector<long> ticks;
  std::istringstream lines(coordinator_log);
  for (std::string line; std::getline(lines, line);) {
    const size_t at = line.find("holding at tick ");
    const size_t missing = line.find(": missing ");
    if (at == std::string::npos || missing == std::string::npos) continue;
    std::istringstream names(line.substr(missing + 10));
    for (std::string name; names >> name;) {
      if (name == who) ticks.push_back(std::stol(line.substr(at + 16)));
    }
  }
  return ticks;
}

// What the caging checks read of steps.csv: the default scene's bodies, row by row.
struct BodiesLog {
  Scene scene = LoadScene(ConfigPath("paper_scene.textproto"));
  std::vector<double> t, ox, oy, ovx, ovy, held, object_age;
  std::vector<std::vector<double>> rx, ry;  // by robot
  std::vector<bool> manipulation;           // the row is of the manipulation phase
};

BodiesLog ReadBodies(const std::string& steps) {
  BodiesLog log;
  log.t = Column(steps, "t_s");
  log.ox = Column(steps, "object_x");
  log.oy = Column(steps, "object_y");
  log.ovx = Column(steps, "object_vx");
  log.ovy = Column(steps, "object_vy");
  log.held = Column(steps, "held");
  log.object_age = Column(steps, "object_age");
  for (int i = 0; i < log.scene.robots(); ++i) {
    log.rx.push_back(Column(steps, "r" + std::to_string(i) + "_x"));
    log.ry.push_back(Column(steps, "r" + std::to_string(i) + "_y"));
  }
  std::istringstream rows(steps);
  std::string row;
  std::getline(rows, row);
  while (std::getline(rows, row)) log.manipulation.push_back(row.find(",manipulation,") != std::string::npos);
  return log;
}

// Every manipulation period of the log through the caging check: the object could never get out (no gap between
// neighbours wide enough, its centre inside the robots' polygon).
void ExpectObjectNeverFree(const BodiesLog& log) {
  const Scene& scene = log.scene;
  CagingOracle oracle(scene.object.radius_m, scene.robot.body_radius_m, scene.contact.overlap_tolerance_m,
                      scene.robots());
  TeamState team(scene.robots());
  long manipulation = 0;
  for (size_t k = 0; k < log.manipulation.size(); ++k) {
    if (!log.manipulation[k]) continue;
    ++manipulation;
    for (int i = 0; i < scene.robots(); ++i) team.q.segment<2>(3 * i) = Eigen::Vector2d(log.rx[i][k], log.ry[i][k]);
    const CageCheck check = oracle.Check(Eigen::Vector2d(log.ox[k], log.oy[k]), team);
    ASSERT_TRUE(check.gaps_closed && check.centre_inside) << "row " << k << ": the object could get out";
  }
  EXPECT_GT(manipulation, 1000);
}

// A robot pressed into the object beyond the contact's tolerance (the verdict counts the period "not caged").
struct Overlap {
  // How long after the object stood still an overlap is taken as one with a standing body (below).
  static constexpr size_t kAfterStandingStill = 5;
  double t_s, depth_m;  // depth beyond the tolerance
  double object_speed_m_s;
  int robot;
  bool held;
  std::optional<size_t> periods_since_the_object_stood_still;  // none if it never did before
  bool while_the_object_stood_still() const {
    return periods_since_the_object_stood_still && *periods_since_the_object_stood_still <= kAfterStandingStill;
  }
};

// The manipulation periods with a robot pressed into the object beyond the tolerance. While the environment is
// silent (down, or stalled by the host) the object's physics, which runs there, stands still: the log repeats the
// object as last measured (its object_age counts up), and a robot that was catching up with it runs into a
// standing body, with its wheels' inertia (10.4 kg of effective mass: closing at 0.6 m/s, 14 mm deep, where the
// free 2 kg object met as fast would give way after 5.5 mm). A late measurement repeats it in the log alone, and
// the robots, working out their contact against it, meet it there too. Such an overlap is marked: one in the five
// periods after the object stood still in the log.
std::vector<Overlap> OverlapsBeyondTolerance(const BodiesLog& log) {
  const Scene& scene = log.scene;
  const double contact = scene.object.radius_m + scene.robot.body_radius_m - scene.contact.overlap_tolerance_m;
  const size_t rows = std::min(log.t.size(), log.manipulation.size());
  std::vector<std::optional<size_t>> since_standing_still(rows);
  for (size_t k = 0; k < rows; ++k) {
    if (log.object_age[k] > 0) since_standing_still[k] = 0;
    else if (k > 0 && since_standing_still[k - 1]) since_standing_still[k] = *since_standing_still[k - 1] + 1;
  }
  std::vector<Overlap> overlaps;
  for (int i = 0; i < scene.robots(); ++i) {
    for (size_t k = 0; k < rows; ++k) {
      const double gap = std::hypot(log.rx[i][k] - log.ox[k], log.ry[i][k] - log.oy[k]) - contact;
      if (!log.manipulation[k] || gap >= 0) continue;
      overlaps.push_back(
          {log.t[k], -gap, std::hypot(log.ovx[k], log.ovy[k]), i, log.held[k] == 1.0, since_standing_still[k]});
    }
  }
  return overlaps;
}

std::string Describe(const std::vector<Overlap>& overlaps) {
  std::ostringstream out;
  for (const Overlap& o : overlaps) {
    out << "robot " << o.robot << " at t = " << o.t_s << " s: " << o.depth_m * 1e3 << " mm beyond the tolerance"
        << ", the object at " << o.object_speed_m_s << " m/s" << (o.held ? ", held" : "")
        << (o.while_the_object_stood_still() ? ", the object standing still" : "") << ", ";
    if (o.periods_since_the_object_stood_still) {
      out << *o.periods_since_the_object_stood_still << " periods after it last stood still\n";
    } else {
      out << "the object never stood still before\n";
    }
  }
  return out.str();
}

// For a failure's message: every process's figures (stale commands, contacts worked out alone, late inputs).
std::string ProcessFigures(const fs::path& out) {
  std::string figures;
  for (const auto& entry : fs::directory_iterator(out / "logs")) {
    if (entry.path().extension() == ".json") figures += entry.path().stem().string() + ": " + ReadFile(entry.path());
  }
  return figures;
}

// The mission was accomplished: object at its goal, robots parked, every clearance kept, the object never free.
//
// One failure of the verdict is the environment's, not the fault handling's: a period "not caged" only because a
// robot pressed into the object beyond the tolerance while the object stood still (above). The environment's kill
// causes it every time (measured: up to 1.7 cm for about five periods); so can a stall of a few periods, which a
// busy host may give any process (an 80 ms freeze of the environment as a robot caught up with the object:
// 1.7 cm; a 40 ms one at another moment: 0.2 cm). Such a mission passes if every overlap beyond the tolerance was
// while the object stood still, none deeper than 1 cm beyond it, and the object could never get out. Without a
// standing object the deepest overlap measured was 0.55-0.71 cm (22 realtime missions, with and without faults).
void ExpectMissionAccomplished(const MissionRun& run) {
  EXPECT_TRUE(run.code == 0 || run.code == 1) << run.output << run.summary;
  const std::string caging_failure = "\"object not caged at every step of the manipulation phase\"";
  const bool success = run.summary.find("\"success\": true") != std::string::npos;
  const bool only_caging = run.summary.find("\"failures\": [" + caging_failure + "]") != std::string::npos;
  const BodiesLog bodies = ReadBodies(run.steps);
  const std::vector<Overlap> overlaps = OverlapsBeyondTolerance(bodies);
  const bool all_while_standing_still = std::all_of(overlaps.begin(), overlaps.end(), [](const Overlap& o) {
    return o.while_the_object_stood_still() && o.depth_m <= 0.01;
  });
  // A caging failure the log shows no overlap for is not explained by one.
  EXPECT_TRUE(success || (only_caging && !overlaps.empty() && all_while_standing_still))
      << Describe(overlaps) << run.summary << ProcessFigures(run.out);
  ExpectObjectNeverFree(bodies);
  EXPECT_GE(Figure(run.summary, "min_robot_object_clearance_m"), -0.02) << run.summary;
  EXPECT_GT(Figure(run.summary, "min_robot_obstacle_clearance_m"), 0.0) << run.summary;
}

// The fault was seen by the system within the bound and got over. On failure the message has what the launcher and
// the coordinator said (when it injected, restarted; which periods were held, for whom) and every process's figures.
void ExpectDetectedAndRecovered(const MissionRun& run, const Fault& fault, double detection_bound) {
  const std::string context = run.output + ReadFile(run.out / "logs" / "coordinator.log") + ProcessFigures(run.out);
  ASSERT_TRUE(fault.detected_s) << fault.kind << " " << fault.participant << " was not detected\n" << context;
  EXPECT_GE(*fault.detected_s, fault.injected_s);
  EXPECT_LE(*fault.detected_s - fault.injected_s, detection_bound) << fault.kind << " " << fault.participant << "\n"
                                                                  << context;
  ASSERT_TRUE(fault.recovered_s) << fault.kind << " " << fault.participant << " was not recovered from\n" << context;
  EXPECT_GE(*fault.recovered_s, *fault.detected_s);
}

// The one fault of a mission that must have succeeded: of that kind, injected into that participant, detected
// within detection_bound and recovered from. Nothing (and the test has failed) when it is not so.
std::optional<Fault> TheOneFaultHandled(const MissionRun& run, const std::string& kind, const std::string& participant,
                                        double detection_bound) {
  ExpectMissionAccomplished(run);
  const std::vector<Fault> faults = Faults(run.summary);
  if (faults.size() != 1) {
    // A death nobody planned: what the process said before it (its log holds every run of it).
    std::string crashed;
    for (const Fault& f : faults) {
      if (f.kind == "crash") crashed += f.participant + ":\n" + ReadFile(run.out / "logs" / (f.participant + ".log"));
    }
    ADD_FAILURE() << faults.size() << " faults in the summary, not 1\n" << run.summary << crashed;
    return std::nullopt;
  }
  EXPECT_EQ(faults[0].kind, kind) << run.summary;
  EXPECT_EQ(faults[0].participant, participant) << run.summary;
  ExpectDetectedAndRecovered(run, faults[0], detection_bound);
  if (!faults[0].detected_s || !faults[0].recovered_s) return std::nullopt;
  return faults[0];
}

// A body (columns PREFIX_x, PREFIX_y: "r1", "object") moves continuously through the whole log: no step longer than
// its fastest motion allows. A participant restarted from the scene's start, not from its state, would jump.
void ExpectNoJump(const std::string& steps, const std::string& prefix) {
  const std::vector<double> x = Column(steps, prefix + "_x"), y = Column(steps, prefix + "_y");
  ASSERT_GT(x.size(), 1000u);
  double longest = 0;
  for (size_t k = 1; k < x.size(); ++k) longest = std::max(longest, std::hypot(x[k] - x[k - 1], y[k] - y[k - 1]));
  EXPECT_LT(longest, 0.05) << prefix << " jumped " << longest << " m between two periods";
}

// Nothing is missing from the log: one row per period, from the first to the last.
void ExpectEveryPeriodLogged(const std::string& steps) {
  const std::vector<double> step = Column(steps, "step");
  for (size_t k = 0; k < step.size(); ++k) ASSERT_EQ(step[k], static_cast<double>(k)) << "row " << k;
}

long HeldRows(const std::string& steps) {
  const std::vector<double> held = Column(steps, "held");
  return std::count(held.begin(), held.end(), 1.0);
}

TEST(Faults, KilledRobotIsRestartedWhereItWasAndTheMissionSucceeds) {
  const MissionRun run = Launch(81, "kill_robot", {"--fault", "kill:robot-1@" + At()});
  const std::optional<Fault> fault = TheOneFaultHandled(run, "kill", "robot-1", kDetectionBound);
  ASSERT_TRUE(fault);
  EXPECT_NEAR(fault->injected_s, kFaultAt, 0.05);
  // While it was missing the periods were held (the others in a safe stop), and the log shows them.
  EXPECT_GT(HeldRows(run.steps), 5);
  EXPECT_NE(ReadFile(run.out / "logs" / "robot-1.log").find("resumed from"), std::string::npos);
  ExpectNoJump(run.steps, "r1");
  ExpectEveryPeriodLogged(run.steps);
}

// A robot is heard through the environment's measurements, and missing once its state is the same in three of them
// in a row: a coordinator held up when the robot dies finds it missing as soon as it runs again, from the
// measurements that came meanwhile. It counted the silence on its own clock before, from its return: a runaway
// robot at a realtime priority, keeping one of the two CPUs, held the coordinator up often enough that its
// detection took some 80 ms. The scene ends 2 s after the faults: the detection is what is read, not the verdict.
TEST(Faults, RobotKilledWhileTheCoordinatorIsFrozenIsMissingOnceTheCoordinatorRuns) {
  SceneEdits edits = kRobotsStartedAroundTheObject;
  edits.push_back({"max_sim_time_s: 120", "max_sim_time_s: " + At(2)});
  const fs::path scene = EditedScene(ScratchDirectory("frozen_coordinator_scene"), edits);
  // The last --config given is the one the launcher reads.
  const MissionRun run = Launch(64, "kill_robot_frozen_coordinator",
                                {"--config", scene.string(), "--fault", "kill:robot-1@" + At(), "--fault",
                                 "freeze:coordinator@" + At() + "+0.03"});
  const std::vector<Fault> faults = Faults(run.summary);
  ASSERT_EQ(faults.size(), 2u) << run.summary;
  EXPECT_EQ(faults[0].participant, "robot-1");
  EXPECT_EQ(faults[1].participant, "coordinator");
  ExpectDetectedAndRecovered(run, faults[0], kDetectionBound);
}

TEST(Faults, KilledEnvironmentIsRestartedWithTheObjectWhereItWas) {
  const MissionRun run = Launch(82, "kill_environment", {"--fault", "kill:environment@" + At()});
  const std::optional<Fault> fault = TheOneFaultHandled(run, "kill", "environment", kDetectionBound);
  ASSERT_TRUE(fault);
  EXPECT_NE(ReadFile(run.out / "logs" / "environment.log").find("resumed the object"), std::string::npos);
  ExpectNoJump(run.steps, "object");
  ExpectEveryPeriodLogged(run.steps);
  // The periods it was down repeat the object as it last measured it, and say so: object_age counts them, 1, 2, ...
  // from the first, which is of the kill; every period held from the kill to the recovery is among them. (A late
  // measurement elsewhere, which a busy host may give, counts too; so may a period held elsewhere for a robot.)
  const BodiesLog log = ReadBodies(run.steps);
  const std::vector<double>& t = log.t;
  const std::vector<double>& age = log.object_age;
  const std::vector<double>& held = log.held;
  ASSERT_TRUE(fault->recovered_s);
  bool aged_from_the_kill = false;
  for (size_t k = 0; k < age.size(); ++k) {
    if (held[k] == 1.0 && fault->injected_s <= t[k] && t[k] <= *fault->recovered_s) {
      EXPECT_GT(age[k], 0) << "held at t = " << t[k] << " s, the object measured";
    }
    if (age[k] == 0) continue;
    EXPECT_EQ(age[k], k > 0 ? age[k - 1] + 1 : 1) << "t = " << t[k] << " s";
    if (age[k] == 1 && std::abs(t[k] - fault->injected_s) < 0.1) aged_from_the_kill = true;
  }
  EXPECT_TRUE(aged_from_the_kill) << "no period repeated the object from the kill on";
  EXPECT_GT(HeldRows(run.steps), 5);
}

// Without a standby a killed coordinator is restarted, and resumes from its state file. That was saved once its last
// period was controlled, just before the period's command went out: the resumed one closes that period and goes on
// with the next.
// (It ran that period again before: every robot refused its command, "for another tick", and the mission's clock
// ran a period behind the wall clock from then on.)
TEST(Faults, KilledCoordinatorIsRestartedAndResumesWithThePeriodAfterItsLast) {
  const MissionRun run = Launch(68, "kill_coordinator", {"--fault", "kill:coordinator@" + At()});
  const std::optional<Fault> fault = TheOneFaultHandled(run, "kill", "coordinator", kDetectionBound);
  ASSERT_TRUE(fault);
  const std::string coordinator_log = ReadFile(run.out / "logs" / "coordinator.log");
  EXPECT_NE(coordinator_log.find("resumed the mission from"), std::string::npos) << coordinator_log;
  for (int i = 0; i < 3; ++i) {
    const std::string robot_log = ReadFile(run.out / "logs" / ("robot-" + std::to_string(i) + ".log"));
    EXPECT_EQ(robot_log.find("for another tick"), std::string::npos) << robot_log << coordinator_log;
  }
  // The periods nobody controlled are reported by the resumed coordinator all at once, each with the samples of its
  // own period: the object slides on in the log as it did, where it stood still from the first of them, 8.8 cm on.
  ExpectNoJump(run.steps, "object");
  ExpectEveryPeriodLogged(run.steps);
}

// The same through a Discovery Server, as across hosts. Discovery through the server makes the gap some 120
// periods, whose statuses name samples as far back by the time the recorder looks for them; the recorder keeps 512
// periods of samples (it kept 64, and the object jumped 9.5 cm in the log). The server hands the restarted
// coordinator the killed one's status reader too, matched until its lease (20 s) ends; that reader is best effort,
// so the wait for the gap's first status to be acknowledged is not held up by it.
TEST(Faults, KilledCoordinatorUnderADiscoveryServerIsRestartedAndEveryPeriodIsLogged) {
  const fs::path dir = ScratchDirectory("discovery_server_of_kill_coordinator");
  // The server on UDP only, as on another host of a LAN. On this host with shared memory it would map its clients'
  // ports, and after a kill those (the killed process never let go of its references to them) stay in /dev/shm
  // until it has gone, past the launcher's clean-up (docs/faults.md).
  const fs::path profile = dir / "server.xml";
  std::ofstream(profile) << R"(<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles>
  <transport_descriptors><transport_descriptor><transport_id>udp</transport_id><type>UDPv4</type>
  </transport_descriptor></transport_descriptors>
  <participant profile_name="server" is_default_profile="true"><rtps>
    <prefix>44.53.00.5f.45.50.52.4f.53.49.4d.41</prefix>
    <userTransports><transport_id>udp</transport_id></userTransports>
    <useBuiltinTransports>false</useBuiltinTransports>
    <builtin><discovery_config><discoveryProtocol>SERVER</discoveryProtocol></discovery_config>
      <metatrafficUnicastLocatorList><locator><udpv4><address>127.0.0.1</address><port>11912</port></udpv4>
      </locator></metatrafficUnicastLocatorList></builtin>
  </rtps></participant>
</profiles></dds>
)";
  Process server = Start({"/usr/bin/fast-discovery-server", "-x", profile.string()}, dir / "server.out");
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  auto stop_server = [&] {
    kill(server.pid, SIGINT);  // the 2.9.1 server stops on SIGINT only
    EXPECT_EQ(server.WaitFor(std::chrono::seconds(10)), 0) << ReadFile(dir / "server.out");
  };
  const MissionRun run = Launch(65, "kill_coordinator_discovery_server",
                                {"--discovery-server", "127.0.0.1:11912", "--fault", "kill:coordinator@" + At()}, "fsm",
                                stop_server);
  const std::optional<Fault> fault = TheOneFaultHandled(run, "kill", "coordinator", kDetectionBound);
  ASSERT_TRUE(fault);
  // The restart and discovery through the server take about 1.2 s here. The wait for the gap's first status to be
  // acknowledged took 2 s more while the killed coordinator's status reader was reliable (3.19 s in all).
  EXPECT_LT(*fault->recovered_s - fault->injected_s, 2.5) << run.summary;
  ExpectNoJump(run.steps, "object");
  ExpectEveryPeriodLogged(run.steps);
}

// The object's physics runs in the environment: without a standby it stands still while the environment is down
// (the test above). With --standby, environment-2 computes every period what the leader computes, and takes over
// in the period the leader goes silent: no period is held, and the object moves on.
// The standby takes over from the killed leader, whose samples are then held back 11 ms for two seconds (a
// period late: the robots' states of the period are in before its measurement is). The killed one, restarted,
// comes back as a standby, comes in step with the late leader from its measurements of the period before, and
// replaces it.
TEST(Faults, HotStandbyEnvironmentTakesOverWithinThePeriodAndMeasuresOn) {
  const MissionRun run = Launch(88, "standby_environment",
                                {"--standby", "--fault", "kill:environment@" + At(), "--fault",
                                 "delay:environment-2@" + At(0.05) + "+2=0.011"});
  ExpectMissionAccomplished(run);
  const std::vector<Fault> faults = Faults(run.summary);
  ASSERT_EQ(faults.size(), 2u) << run.summary;
  EXPECT_EQ(faults[0].participant, "environment");
  ExpectDetectedAndRecovered(run, faults[0], 2 * kPeriod);  // detected at the standby's first object
  // No period was held for the environment in the second after the kill. (A stall of the host may hold one, for
  // a robot or an environment, at any time of any realtime run: on a host busy compiling, one held robot-0 for 8
  // periods 41 s after the kill.)
  const std::string coordinator_log = ReadFile(run.out / "logs" / "coordinator.log");
  const std::string standby_log = ReadFile(run.out / "logs" / "environment-2.log");
  const std::string restarted_log = ReadFile(run.out / "logs" / "environment.log");
  for (long tick : HoldsFor(coordinator_log, "environment")) {
    const double t = tick * kPeriod;
    EXPECT_FALSE(t >= faults[0].injected_s && t <= faults[0].injected_s + 1.0)
        << "held for the environment at t = " << t << " s\n" << coordinator_log << standby_log << restarted_log;
  }
  EXPECT_NE(standby_log.find("taking over at tick"), std::string::npos) << standby_log;
  // The restarted replica came back as a standby: it took the object from the leader, not from its state file.
  EXPECT_EQ(restarted_log.find("resumed the object"), std::string::npos) << restarted_log;
  // In the half second after the kill a new measurement came in every period but a few: the period the delay
  // begins in (its measurement comes in the next one) and one or two of the late leader's, later still while the
  // restarted replica starts and joins (seen 5 ms later than the delay, 0.1 s before the replica's first period). A period computed from the measurement before repeats it in the log: the object and
  // every robot where they were. (Whether the object moved says little: pushed through its cage, it stops under
  // friction between pushes, in about 200 of the 500 periods before a kill at 30 s from the scene's own start.)
  const std::vector<double> t = Column(run.steps, "t_s");
  const std::vector<std::vector<double>> measured = {
      Column(run.steps, "object_x"), Column(run.steps, "object_y"), Column(run.steps, "object_vx"),
      Column(run.steps, "r0_x"),     Column(run.steps, "r1_x"),     Column(run.steps, "r2_x")};
  std::vector<double> repeated;
  for (size_t k = 1; k < t.size(); ++k) {
    if (t[k] < faults[0].injected_s || t[k] > faults[0].injected_s + 0.5) continue;
    if (std::all_of(measured.begin(), measured.end(), [&](const auto& c) { return c[k] == c[k - 1]; })) {
      repeated.push_back(t[k]);
    }
  }
  EXPECT_LE(repeated.size(), 3u) << "periods without a new measurement after the kill, at t = "
                                 << ::testing::PrintToString(repeated);
  // The restarted replica replaced the late leader within half a second of its start (ten periods to come in step).
  // (Whether a standby or the leader was killed, the other one leads after the kill: only a standby in step takes
  // over.)
  const size_t restart = restarted_log.rfind("standing by as replica");
  ASSERT_NE(restart, std::string::npos) << restarted_log;
  const std::string after_restart = restarted_log.substr(restart);
  std::smatch takeover;
  ASSERT_TRUE(std::regex_search(after_restart, takeover, std::regex("taking over at tick ([0-9]+)"))) << restarted_log;
  EXPECT_LE(std::stol(takeover[1].str()), 50) << restarted_log;
  ExpectNoJump(run.steps, "object");
  ExpectEveryPeriodLogged(run.steps);
}

// Two faults a twentieth of a second apart leave no replica in step: the standby frozen for half a second (back, it
// needs ten periods of the leader's objects to come in step), and the leader killed five periods after its return.
// Before, neither replica ever measured again and the coordinator held to the end of the mission's time. The
// standby now leads once no measurement of the leader has come for twenty of its periods, from the leader's newest
// object: nobody measured meanwhile, and the object stood still (it does not jump on in the log).
TEST(Faults, StandbyEnvironmentNotInStepTakesOverFromALeaderSilentForTwentyPeriods) {
  const MissionRun run = Launch(69, "standby_not_in_step",
                                {"--standby", "--fault", "freeze:environment-2@" + At() + "+0.5", "--fault",
                                 "kill:environment@" + At(0.55)});
  ExpectMissionAccomplished(run);
  const std::vector<Fault> faults = Faults(run.summary);
  ASSERT_EQ(faults.size(), 2u) << run.summary;
  // The standby's freeze, which nothing on the wire shows, is seen by its supervisor when the kernel stops it, and
  // is over when it is continued.
  EXPECT_EQ(faults[0].participant, "environment-2");
  ExpectDetectedAndRecovered(run, faults[0], 2 * kPeriod);
  if (faults[0].recovered_s) {
    EXPECT_GE(*faults[0].recovered_s - faults[0].injected_s, 0.49) << run.summary;
  }
  EXPECT_EQ(faults[1].participant, "environment");
  ExpectDetectedAndRecovered(run, faults[1], kDetectionBound);
  const std::string standby_log = ReadFile(run.out / "logs" / "environment-2.log");
  EXPECT_NE(standby_log.find("was not in step"), std::string::npos) << standby_log;
  // The environment was missing for at most the twenty periods and the few the coordinator takes to notice.
  EXPECT_LE(*faults[1].recovered_s - faults[1].injected_s, 0.5) << run.summary;
  EXPECT_LE(HeldRows(run.steps), 40) << run.summary;
  ExpectNoJump(run.steps, "object");
  ExpectEveryPeriodLogged(run.steps);
}

// A change of the coordinator a robot follows, as its log has it: "following coordinator 2 (term 2) from tick 3002,
// after coordinator 1 (term 1)".
struct Switch {
  wire::Lead to, from;
  long tick = 0;
};
std::vector<Switch> Switches(const std::string& robot_log) {
  std::vector<Switch> switches;
  std::istringstream lines(robot_log);
  for (std::string line; std::getline(lines, line);) {
    Switch s;
    const char* format = "%*s following coordinator %u (term %u) from tick %ld, after coordinator %u (term %u)";
    if (std::sscanf(line.c_str(), format, &s.to.member, &s.to.term, &s.tick, &s.from.member, &s.from.term) == 5) {
      switches.push_back(s);
    }
  }
  return switches;
}

// The terms a coordinator's log says it took over under ("... taking over at tick 3002 in phase manipulation under
// term 2 ...").
std::set<std::uint32_t> TakeoverTerms(const std::string& coordinator_log) {
  std::set<std::uint32_t> terms;
  for (size_t at = coordinator_log.find(" under term "); at != std::string::npos;
       at = coordinator_log.find(" under term ", at + 1)) {
    terms.insert(static_cast<std::uint32_t>(std::stoul(coordinator_log.substr(at + 12))));
  }
  return terms;
}

// The standby takes over from the killed leader within ten periods, in the phase the mission was in, and every
// robot follows it from then on. A whole-host stall of this virtual machine (tens of milliseconds now and then)
// may make a coordinator take over from one that was only stalled: the robots then follow the higher term, as the
// replaced one does, so no robot ever goes back to a coordinator it left.
TEST(Faults, HotStandbyTakesOverFromAKilledCoordinatorInTheSamePhase) {
  const MissionRun run = Launch(83, "kill_coordinator", {"--standby", "--fault", "kill:coordinator@" + At()});
  const std::optional<Fault> fault = TheOneFaultHandled(run, "kill", "coordinator", kDetectionBound);
  ASSERT_TRUE(fault);
  EXPECT_LE(*fault->recovered_s - fault->injected_s, 10 * kPeriod) << "takeover took too long";
  const std::string standby_log = ReadFile(run.out / "logs" / "coordinator-2.log");
  // The killed coordinator's log, and its successor's (the same name).
  const std::string restarted_log = ReadFile(run.out / "logs" / "coordinator.log");
  EXPECT_NE(standby_log.find("taking over at tick"), std::string::npos) << standby_log;
  EXPECT_NE(standby_log.find("in phase manipulation"), std::string::npos) << standby_log;
  const std::map<std::uint32_t, std::set<std::uint32_t>> takeovers = {{1, TakeoverTerms(restarted_log)},
                                                                      {2, TakeoverTerms(standby_log)}};
  // The launcher times the kill from its own start of the mission, and the mission's ticks may run a period or two
  // behind that: after a kill at 30.010 s (tick 3001 by the launcher's clock, in a mission from the scene's own
  // start) the standby's first command was of tick 3000. Within ten periods of the kill, either way.
  const long kill_tick = std::lround(fault->injected_s / kPeriod);
  std::optional<wire::Lead> last_followed;
  for (const char* robot : {"robot-0", "robot-1", "robot-2"}) {
    const std::string log = ReadFile(run.out / "logs" / (std::string(robot) + ".log"));
    const std::string figures = ReadFile(run.out / "logs" / (std::string(robot) + ".json"));
    const std::string context = std::string(robot) + ":\n" + log + standby_log + restarted_log;
    const std::vector<Switch> switches = Switches(log);
    EXPECT_EQ(Figure(figures, "coordinator_switches"), static_cast<double>(switches.size())) << context;
    ASSERT_FALSE(switches.empty()) << context;
    bool followed_the_standby_at_the_kill = false;
    wire::Lead followed{1, 1};  // the first leader's
    for (const Switch& s : switches) {
      // From the one it followed, to one that took over from it under a higher term: never back.
      EXPECT_EQ(s.from.member, followed.member) << context;
      EXPECT_EQ(s.from.term, followed.term) << context;
      EXPECT_GT(s.to.term, s.from.term) << context;
      EXPECT_TRUE(takeovers.count(s.to.member) && takeovers.at(s.to.member).count(s.to.term))
          << "coordinator " << s.to.member << " never took over under term " << s.to.term << "\n" << context;
      followed_the_standby_at_the_kill |= s.to.member == 2 && std::abs(s.tick - kill_tick) <= 10;
      followed = s.to;
    }
    EXPECT_TRUE(followed_the_standby_at_the_kill) << context;
    // Every robot ends with the same coordinator.
    if (last_followed) {
      EXPECT_EQ(followed.member, last_followed->member) << context;
      EXPECT_EQ(followed.term, last_followed->term) << context;
    }
    last_followed = followed;
  }
  ExpectEveryPeriodLogged(run.steps);
}

TEST(Faults, FrozenRobotIsDetectedWithinFivePeriodsAndTheMissionSucceeds) {
  const MissionRun run = Launch(84, "freeze_robot", {"--fault", "freeze:robot-2@" + At() + "+1.5"});
  const std::optional<Fault> fault = TheOneFaultHandled(run, "freeze", "robot-2", kDetectionBound);
  ASSERT_TRUE(fault);
  EXPECT_GE(*fault->recovered_s - fault->injected_s, 1.4) << "recovered before it was continued";
  ExpectNoJump(run.steps, "r2");
}

// A robot's loop that runs on without blocking (a runaway) at its realtime priority is ended by the kernel once it
// has run 0.2 s so (RLIMIT_RTTIME), and restarted where the robot was: the mission goes on. Without the limit
// it would spin through the fault's 5 s, and an endless loop for good, holding a CPU from every process of the
// normal scheduler.
TEST(Faults, RunawayRobotIsEndedByTheKernelAndRestartedWhereItWas) {
  if (!HostGrantsRealtimePriority()) {
    GTEST_SKIP() << "this host refuses SCHED_RR: nothing ends a runaway at the normal scheduler's priority";
  }
  const MissionRun run = Launch(66, "runaway_robot", {"--fault", "spin:robot-1@" + At() + "+5"});
  const std::optional<Fault> fault = TheOneFaultHandled(run, "spin", "robot-1", kDetectionBound);
  ASSERT_TRUE(fault);
  // Ended at 0.2 s, restarted 0.2 s after, in step again within a few periods: well before the 5 s were over.
  EXPECT_LE(*fault->recovered_s - fault->injected_s, 1.0) << run.summary << run.output;
  const std::string robot_log = ReadFile(run.out / "logs" / "robot-1.log");
  EXPECT_NE(robot_log.find("robot-1: ran 0.2 s at a realtime priority without blocking (RLIMIT_RTTIME): a runaway, "
                           "ended"),
            std::string::npos)
      << robot_log;
  // The restarted process ran at the priority too (its figures are written at the end).
  EXPECT_EQ(Figure(ReadFile(run.out / "logs" / "robot-1.json"), "realtime_priority"), 20.0);
  ExpectNoJump(run.steps, "r1");
  ExpectEveryPeriodLogged(run.steps);
}

// The link between two hosts (TwoHosts) down for half a second in the manipulation phase of a realtime mission
// started by hand across them: the coordinator, the environment, the robots and the recorder on one host, and the
// standby coordinator and environment on the other. Nothing passes either way, and both sides run on. The standbys
// hear neither their leaders nor the robots: they are the ones cut off, and stay standbys, as a standby that hears
// no robot does not take over. Had they taken over under term 2 on their side of the cut, the environment would
// move the object by the robots' last states alone, and once the link was back everyone would follow the higher
// term: the object and the robots would come apart (a robot 17 cm into the object, not caged).
TEST(Faults, StandbysCutOffFromTheRobotsDoNotTakeOver) {
  const int domain = 60;
  const fs::path dir = ScratchDirectory("two_hosts_standbys_cut_off");
  TwoHosts hosts(dir);
  if (!hosts.available()) {
    GTEST_SKIP() << "no two hosts here: " << hosts.why_not();
  }
  HandStartedFlags flags;
  flags.every = {"--mode", "realtime"};
  flags.agent = {"--agent", "fsm", "--seed", "1"};
  flags.services = {"--realtime-priority", "20"};
  flags.leaders_host = 1;
  flags.recorder_host = 1;
  flags.standbys_host = 0;
  flags.config = FaultScene(dir);
  MissionRun run;
  run.code = RunAcrossTwoHosts(hosts, domain, dir, flags, [&](Process&) {
    // The mission starts within a second of the recorder: kFaultAt + 1 s on, it is in its manipulation phase.
    std::this_thread::sleep_for(std::chrono::duration<double>(kFaultAt + 1));
    ASSERT_TRUE(hosts.CutLink());
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    ASSERT_TRUE(hosts.RestoreLink());
  });
  run.out = dir / "out";
  run.summary = ReadFile(run.out / "summary.json");
  run.steps = ReadFile(run.out / "steps.csv");
  run.output = ReadFile(dir / "recorder.log");
  const std::string logs = ReadFile(dir / "coordinator.log") + ReadFile(dir / "coordinator-2.log") +
                           ReadFile(dir / "environment.log") + ReadFile(dir / "environment-2.log");
  ExpectMissionAccomplished(run);
  EXPECT_EQ(run.code, 0) << run.output << logs;
  ExpectEveryPeriodLogged(run.steps);
  ExpectNoJump(run.steps, "object");
  EXPECT_LE(HeldRows(run.steps), 20) << run.summary << logs;
  // The cut was seen, from the side without the robots: by the standby coordinator, and by the standby environment
  // when it was still a standby then. (Across a link a standby may take over from a live leader whose sample came
  // late, now and then, by design and handed back by term; then the replica beside the robots is the standby, and
  // takes over at the cut, as it should.)
  EXPECT_NE(logs.find("cut off from them, not taking over"), std::string::npos) << logs;
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
}

// The deploy tool against a running mission: caging-fault delays every sample robot-0 publishes; and, from the
// launcher, the coordinator loses half of robot-1's states for 3 s (the paper's loss of partial state information)
// and then sees robot-2's state stuck for 2 s (a sensor that keeps sending an old value). Its verdict is not read,
// so it runs the published DTMC, the default agent (manipulation from 3.0 s to 16.5 s with seed 1, done at 21.3 s).
TEST(Faults, DelayedParticipantAndLostOrStuckMeasurementsAreNoticedByTheCoordinator) {
  const int domain = 85;
  const fs::path dir = ScratchDirectory("delay_tool");
  Process injector = Start({Bin("caging-fault"), "--config", FaultScene(dir).string(), "--domain",
                            std::to_string(domain), "--transport", "udp", "--fault",
                            "delay:robot-0@" + At(2) + "+2=0.03"},
                           dir / "fault.out");
  const MissionRun run = Launch(domain, "delay",
                                {"--transport", "udp", "--fault", "drop:robot-1@" + At(4) + "+3=0.5", "--fault",
                                 "stale:robot-2@" + At(7.5) + "+2"},
                                "dtmc");
  EXPECT_EQ(injector.WaitFor(std::chrono::seconds(30)), 0) << ReadFile(dir / "fault.out");
  EXPECT_TRUE(run.code == 0 || run.code == 1) << run.output;
  const std::string robot_log = ReadFile(run.out / "logs" / "robot-0.log");
  EXPECT_NE(robot_log.find("every sample delayed by 0.030 s"), std::string::npos) << robot_log;
  // The coordinator reported robot-0 late while the delay lasted: it is in the status, hence held or logged.
  const std::string coordinator_figures = ReadFile(run.out / "logs" / "coordinator.json");
  EXPECT_GT(Figure(coordinator_figures, "late_robot_periods"), 100.0) << coordinator_figures;
  const std::vector<Fault> faults = Faults(run.summary);
  ASSERT_EQ(faults.size(), 2u) << run.summary;  // the launcher's own; the tool's delay is not the launcher's
  EXPECT_EQ(faults[0].kind, "drop");
  ExpectDetectedAndRecovered(run, faults[0], kDetectionBound);
  EXPECT_GE(*faults[0].recovered_s, faults[0].injected_s + 3.0) << "a drop is over when its window is";
  EXPECT_EQ(faults[1].kind, "stale");
  ExpectDetectedAndRecovered(run, faults[1], kDetectionBound);
  EXPECT_GE(*faults[1].recovered_s, faults[1].injected_s + 2.0) << "a stuck state is over when its window is";
  EXPECT_NE(ReadFile(run.out / "logs" / "coordinator.log").find("robot 1's states dropped"), std::string::npos);
}

// A Discovery Server on the mission's host, with shared memory, maps its clients' ports. After a kill the killed
// process's references to the others' ports are never let go, so those files outlast the mission while the server
// maps them, past the launcher's clean-up. The next launch removes them, kill or no kill: the launcher removes
// what nobody maps at its start too.
TEST(Faults, TheNextLaunchRemovesWhatAKillLeftWhileADiscoveryServerMappedIt) {
  const int domain = 63;
  const std::set<std::string> before = SharedMemoryFiles();
  const fs::path dir = ScratchDirectory("discovery_server_debris");
  const fs::path scene = EditedScene(dir, "max_sim_time_s: 120", "max_sim_time_s: 6");
  auto launch = [&](const std::string& name, const std::vector<std::string>& extra) {
    Process process = Start(RealtimeMission(scene, dir / name, domain, "fsm", extra), dir / (name + ".out"));
    EXPECT_EQ(process.WaitFor(std::chrono::seconds(60)), 1) << "too short a mission to succeed\n"
                                                             << ReadFile(dir / (name + ".out"));
  };
  Process server = Start({"/usr/bin/fast-discovery-server", "-i", "0", "-l", "127.0.0.1", "-p", "11913"},
                         dir / "server.out");
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  launch("with_server", {"--discovery-server", "127.0.0.1:11913", "--fault", "kill:coordinator@3"});
  kill(server.pid, SIGINT);  // the 2.9.1 server stops on SIGINT only
  EXPECT_EQ(server.WaitFor(std::chrono::seconds(10)), 0) << ReadFile(dir / "server.out");
  ASSERT_NE(SharedMemoryFilesAddedSince(before), std::set<std::string>{})
      << "the kill left nothing behind under the server: the case this test is about did not arise";
  launch("after", {});
  EXPECT_EQ(SharedMemoryFilesAddedSince(before), std::set<std::string>{}) << "shared-memory files left behind";
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
}

// The state files a mission leaves in its --out directory are that mission's: a new mission in the same
// directory starts from the scene, not where the last one ended.
TEST(Faults, AnEarlierMissionsStateFilesAreNotResumed) {
  const int domain = 80;
  const fs::path dir = ScratchDirectory("stale_state");
  fs::create_directories(dir / "out" / "state");
  replication::StateFile(dir / "out" / "state" / "robot-0.state").Save({40, 40, 0, 0, 0, 0, 0, 0, 0});
  replication::StateFile(dir / "out" / "state" / "environment.state").Save({40, 40});
  const fs::path scene = EditedScene(dir, "max_sim_time_s: 120", "max_sim_time_s: 1");
  Process launch = Start({Bin("caging-launch"), "--config", scene.string(), "--out", (dir / "out").string(),
                          "--domain", std::to_string(domain), "--mode", "realtime", "--transport", "udp", "--quiet"},
                         dir / "launch.out");
  EXPECT_EQ(launch.WaitFor(std::chrono::seconds(60)), 1) << "too short a mission to succeed\n" << ReadFile(dir / "launch.out");
  const std::string steps = ReadFile(dir / "out" / "steps.csv");
  const Scene start = LoadScene(scene.string());
  ASSERT_GT(Column(steps, "r0_x").size(), 50u);
  EXPECT_NEAR(Column(steps, "r0_x")[0], start.robot_start[0].x(), 0.01);
  EXPECT_NEAR(Column(steps, "object_x")[0], start.object_start.x(), 0.01);
  EXPECT_EQ(ReadFile(dir / "out" / "logs" / "robot-0.log").find("resumed"), std::string::npos);
  EXPECT_EQ(ReadFile(dir / "out" / "logs" / "environment.log").find("resumed"), std::string::npos);
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
}

TEST(Faults, BadFaultSpecsAreRefusedBeforeAnythingStarts) {
  const fs::path dir = ScratchDirectory("bad_faults");
  for (const auto& [spec, message] : std::vector<std::pair<std::string, std::string>>{
           {"explode:robot-1@3", "unknown kind 'explode'"},
           {"kill:robot-9@3", "the scene has robots robot-0..robot-2"},
           {"kill:robot-1", "caging-launch needs the time @T"},
           {"freeze:robot-1@3", "freeze needs +DURATION > 0"},
           {"delay:robot-1@3+1", "delay needs =SECONDS > 0"},
           {"drop:robot-1@3+1=1.5", "drop needs =PROBABILITY in (0, 1]"},
           {"spin:robot-1@3", "spin needs +DURATION > 0"},
           {"spin:robot-1@3+1=2", "spin takes no =VALUE"},
           {"kill:coordinator-2@3", "there is no coordinator-2 without --standby"},
           {"freeze:environment-2@3+1", "there is no environment-2 without --standby"},
           {"kill:robot-1@-3", "the time must be a finite number >= 0"}}) {
    SCOPED_TRACE(spec);
    ExpectRefused({Bin("caging-launch"), "--config", ConfigPath("paper_scene.textproto"), "--out",
                   (dir / "out").string(), "--mode", "realtime", "--fault", spec},
                  dir / "launch.out", message);
    EXPECT_FALSE(fs::exists(dir / "out" / "summary.json"));
  }
  ExpectRefused({Bin("caging-launch"), "--config", ConfigPath("paper_scene.textproto"), "--out", (dir / "out").string(),
                 "--fault", "kill:robot-1@3"},
                dir / "launch.out", "need --mode realtime");
}

}  // namespace
}  // namespace caging::testing
