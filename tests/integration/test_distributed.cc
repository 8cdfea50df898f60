// The distributed system as a user runs it: real processes over real Fast DDS, each test on a domain id of its
// own, and nothing left behind (no process, no shared-memory file).
#include <gtest/gtest.h>
#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "bus.h"
#include "busy_loop.h"
#include "processes.h"
#include "run_outputs.h"
#include "caging/io/config.h"
#include "caging/recording/mcap_reader.h"
#include "caging/plant/physics.h"
#include "wire.h"

namespace caging::testing {
namespace {

// A whole mission's recording: every message but /config's, a record a period.
std::vector<std::string> MissionMessages(const fs::path& path) {
  std::vector<std::string> messages = RecordedMessages(path);
  EXPECT_GT(messages.size(), 18000u) << path;
  return messages;
}

// A 3-robot lockstep mission's processes pinned over `cpus` as the launcher places them: the environment and the
// coordinator on the first, the robots round-robin from the second on, the recorder on the second. The figures
// in `logs` say where every thread of each process ran at its end.
void ExpectPlacedOver(const std::vector<int>& cpus, const fs::path& logs) {
  ASSERT_FALSE(cpus.empty());
  const std::vector<std::pair<std::string, size_t>> cpu_index = {
      {"environment", 0}, {"coordinator", 0}, {"robot-0", 1}, {"robot-1", 2}, {"robot-2", 3}, {"recorder", 1}};
  for (const auto& [who, index] : cpu_index) {
    const std::string figures = ReadFile(logs / (who + ".json"));
    EXPECT_EQ(Figure(figures, "cpu"), cpus[index % cpus.size()]) << who << ": " << figures;
  }
}

// caging-sim on the default scene, into dir/sim: what a lockstep mission's log must equal, byte for byte.
void RunCagingSim(const fs::path& dir, const std::string& agent = "dtmc") {
  Process sim = Start({Bin("caging-sim"), "--config", ConfigPath("paper_scene.textproto"), "--out", (dir / "sim").string(),
                       "--agent", agent, "--quiet"},
                      dir / "sim.out");
  ASSERT_EQ(sim.WaitFor(std::chrono::seconds(60)), 0) << ReadFile(dir / "sim.out");
}

TEST(Lockstep, MissionSucceedsAndEqualsTheOneProcessSimulatorByteForByte) {
  const int domain = 71;
  const std::set<std::string> shm_before = SharedMemoryFiles();
  const fs::path dir = ScratchDirectory("lockstep");
  RunCagingSim(dir);
  if (::testing::Test::HasFatalFailure()) return;
  Process launch = Start({Bin("caging-launch"), "--config", ConfigPath("paper_scene.textproto"), "--out",
                          (dir / "launch").string(), "--domain", std::to_string(domain), "--mode", "lockstep"},
                         dir / "launch.out");
  ASSERT_EQ(launch.WaitFor(std::chrono::seconds(120)), 0) << ReadFile(dir / "launch.out");

  const std::string sim_log = ReadFile(dir / "sim" / "steps.csv"), launch_log = ReadFile(dir / "launch" / "steps.csv");
  ASSERT_GT(sim_log.size(), 1000u);
  EXPECT_TRUE(sim_log == launch_log) << "the distributed log differs from caging-sim's";
  EXPECT_EQ(WithoutWallTime(ReadFile(dir / "sim" / "summary.json")), WithoutWallTime(ReadFile(dir / "launch" / "summary.json")));
  EXPECT_NE(ReadFile(dir / "launch" / "summary.json").find("\"success\": true"), std::string::npos);
  // The recording made from the wire carries what caging-sim's carries from memory, period by period (only
  // /config differs: it names the program that wrote it).
  const std::vector<std::string> sim_messages = MissionMessages(dir / "sim" / "run.mcap");
  const std::vector<std::string> launch_messages = MissionMessages(dir / "launch" / "run.mcap");
  EXPECT_EQ(sim_messages.size(), launch_messages.size());
  for (size_t k = 0; k < std::min(sim_messages.size(), launch_messages.size()); ++k) {
    if (sim_messages[k] == launch_messages[k]) continue;
    ADD_FAILURE() << "message " << k << " differs: caging-sim's is on " << sim_messages[k].substr(0, 40)
                  << ", caging-launch's on " << launch_messages[k].substr(0, 40);
    break;
  }
  // Progress while it ran, and every process's figures.
  EXPECT_NE(ReadFile(dir / "launch.out").find("phase=manipulation"), std::string::npos);
  for (const char* who : {"coordinator", "environment", "robot-0", "robot-1", "robot-2"}) {
    const std::string figures = ReadFile(dir / "launch" / "logs" / (std::string(who) + ".json"));
    EXPECT_NE(figures.find("\"ticks\": "), std::string::npos) << who << ": " << figures;
  }
  for (const char* robot : {"robot-0", "robot-1", "robot-2"}) {
    const std::string figures = ReadFile(dir / "launch" / "logs" / (std::string(robot) + ".json"));
    EXPECT_EQ(Figure(figures, "commands_rejected"), 0.0) << robot << ": " << figures;
  }
  // Pinned over the CPUs the launcher may use (this test's), none of them held by other work on a host that runs
  // nothing but the test.
  const std::vector<int> allowed = wire::AllowedCpus();
  ASSERT_FALSE(allowed.empty());
  EXPECT_EQ(Figure(ReadFile(dir / "launch" / "logs" / "recorder.json"), "pinned_cpus"),
            static_cast<double>(allowed.size()))
      << ReadFile(dir / "launch.out");
  ExpectPlacedOver(allowed, dir / "launch" / "logs");
  // Every process's CPU over the mission: some, and no more than the CPUs it may use could give in its time.
  const double wall_s = Figure(ReadFile(dir / "launch" / "summary.json"), "wall_time_s");
  for (const char* who : {"coordinator", "environment", "robot-0", "robot-1", "robot-2", "recorder"}) {
    const std::string figures = ReadFile(dir / "launch" / "logs" / (std::string(who) + ".json"));
    EXPECT_GT(Figure(figures, "mission_cpu_s"), 0.0) << who << ": " << figures;
    EXPECT_LE(Figure(figures, "mission_cpu_s"), static_cast<double>(allowed.size()) * wall_s) << who << ": " << figures;
  }
  // The host's idle CPUs were kept polling while it ran (--cpu-idle poll, the default), where the system lets a
  // process ask for it and the kernel idles its CPUs by the request (it has a cpuidle driver).
  const bool may_ask = access("/dev/cpu_dma_latency", W_OK) == 0 && wire::CpuIdleDriver() != "none";
  EXPECT_EQ(Figure(ReadFile(dir / "launch" / "logs" / "recorder.json"), "idle_cpu_polling"), may_ask ? 1.0 : 0.0);
  // Nothing left behind.
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
  EXPECT_EQ(SharedMemoryFilesAddedSince(shm_before), std::set<std::string>{});
}

TEST(Lockstep, ANumericalFaultEndsTheMissionWithCagingSimsVerdict) {
  // A robot that starts at x = 1e154: the phase error overflows in the first period. The distributed mission stops
  // there as caging-sim does, with the same log and the same verdict naming the fault, and leaves no partial file.
  const int domain = 92;
  const fs::path dir = ScratchDirectory("lockstep_numerical_fault");
  const fs::path config = SceneThatOverflows(dir);
  ASSERT_FALSE(config.empty());
  Process sim = Start({Bin("caging-sim"), "--config", config.string(), "--out", (dir / "sim").string(), "--quiet"},
                      dir / "sim.out");
  EXPECT_EQ(sim.WaitFor(std::chrono::seconds(60)), 3) << ReadFile(dir / "sim.out");
  Process launch = Start({Bin("caging-launch"), "--config", config.string(), "--out", (dir / "launch").string(),
                          "--domain", std::to_string(domain), "--quiet"},
                         dir / "launch.out");
  EXPECT_EQ(launch.WaitFor(std::chrono::seconds(60)), 3) << ReadFile(dir / "launch.out");
  const std::string summary = ReadFile(dir / "launch" / "summary.json");
  EXPECT_NE(summary.find("\"failures\": [\"numerical fault: non-finite"), std::string::npos) << summary;
  EXPECT_EQ(WithoutWallTime(ReadFile(dir / "sim" / "summary.json")), WithoutWallTime(summary));
  EXPECT_TRUE(ReadFile(dir / "sim" / "steps.csv") == ReadFile(dir / "launch" / "steps.csv"));
  EXPECT_FALSE(fs::exists(dir / "launch" / "steps.csv.partial"));
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
}

TEST(Lockstep, TheRecoveringDtmcRunsTheSameMissionAsInOneProcess) {
  // The agent that may go back a phase, named to the launcher as to caging-sim: the same log and verdict.
  const int domain = 90;
  const fs::path dir = ScratchDirectory("lockstep_recovering");
  RunCagingSim(dir, "dtmc-recovering");
  if (::testing::Test::HasFatalFailure()) return;
  Process launch = Start({Bin("caging-launch"), "--config", ConfigPath("paper_scene.textproto"), "--out",
                          (dir / "launch").string(), "--domain", std::to_string(domain), "--mode", "lockstep",
                          "--agent", "dtmc-recovering", "--quiet"},
                         dir / "launch.out");
  ASSERT_EQ(launch.WaitFor(std::chrono::seconds(120)), 0) << ReadFile(dir / "launch.out");
  EXPECT_TRUE(ReadFile(dir / "sim" / "steps.csv") == ReadFile(dir / "launch" / "steps.csv"));
  const std::string summary = ReadFile(dir / "launch" / "summary.json");
  EXPECT_EQ(WithoutWallTime(ReadFile(dir / "sim" / "summary.json")), WithoutWallTime(summary));
  EXPECT_NE(summary.find("\"agent\": \"dtmc-recovering\""), std::string::npos) << summary;
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
}

// A host busy with other work: a busy loop on the second CPU the launcher may use, where the recorder runs beside
// robots, pinned there all the same (--pin-cpus on). The mission is slower (some 4 s for these 10 simulated seconds,
// against 0.4), but the recorder, behind the mission's processes there (nice 5) and not starved by the loop, takes
// every period in, the last one too: the environment waits until its last measurement is acknowledged before it
// leaves. Without that wait the last period went unrecorded in 4 of 12 such missions (this test failed in 3 of 9);
// with the recorder on SCHED_IDLE, 513 of 6246 periods were recorded.
TEST(Lockstep, ABusyLoopOnTheRecordersCpuSlowsTheMissionButNoPeriodGoesUnrecorded) {
  const std::vector<int> allowed = wire::AllowedCpus();
  if (allowed.size() < 2) GTEST_SKIP() << "one CPU to run on: none other for the busy loop";
  const int domain = 62;
  const std::set<std::string> shm_before = SharedMemoryFiles();
  const fs::path dir = ScratchDirectory("lockstep_busy_cpu");
  const fs::path scene = EditedScene(dir, "max_sim_time_s: 120", "max_sim_time_s: 10");
  Process busy;  // the busy loop, pinned to that CPU
  busy.pid = StartBusyLoop(allowed[1]);
  ASSERT_GE(busy.pid, 0);
  Process launch = Start({Bin("caging-launch"), "--config", scene.string(), "--out", (dir / "launch").string(),
                          "--domain", std::to_string(domain), "--mode", "lockstep", "--pin-cpus", "on"},
                         dir / "launch.out");
  const int code = launch.WaitFor(std::chrono::seconds(120));
  EXPECT_EQ(waitpid(busy.pid, nullptr, WNOHANG), 0) << "the busy loop ended before the mission did";
  kill(busy.pid, SIGKILL);
  busy.Wait();
  // The scene's 10 s end before the goal: the mission fails (1), not a process or the recording (3).
  EXPECT_EQ(code, 1) << ReadFile(dir / "launch.out");
  const std::string summary = ReadFile(dir / "launch" / "summary.json");
  EXPECT_EQ(Figure(summary, "steps"), 1000.0) << summary;
  EXPECT_EQ(summary.find("the recorder has periods up to"), std::string::npos) << summary;
  EXPECT_EQ(Figure(ReadFile(dir / "launch" / "logs" / "recorder.json"), "periods"), 1000.0);
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
  EXPECT_EQ(SharedMemoryFilesAddedSince(shm_before), std::set<std::string>{});
}

// The default placement of a lockstep mission beside other work: the processes are pinned over the CPUs where a
// process woken would not wait for that work (`held`: whether a busy loop on the second CPU holds it, as a process
// on the normal scheduler does, or not, as one on SCHED_IDLE does not: a woken batch thread preempts it). A CPU
// held is left out, said so (on two CPUs, every process goes to the first). Pinned beside a loop that holds its
// CPU, a woken process of the mission waits for the loop's time slice, and every tick with it (the test above).
void ExpectPinnedBesideABusyLoop(int policy, bool held, int domain) {
  const std::vector<int> allowed = wire::AllowedCpus();
  if (allowed.size() < 2) GTEST_SKIP() << "one CPU to run on: none to leave out";
  const std::set<std::string> shm_before = SharedMemoryFiles();
  const fs::path dir = ScratchDirectory("lockstep_beside_a_busy_loop");
  const fs::path scene = EditedScene(dir, "max_sim_time_s: 120", "max_sim_time_s: 10");
  Process busy;
  busy.pid = StartBusyLoop(allowed[1], policy);
  ASSERT_GE(busy.pid, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // spinning by then
  Process launch = Start({Bin("caging-launch"), "--config", scene.string(), "--out", (dir / "launch").string(),
                          "--domain", std::to_string(domain), "--mode", "lockstep"},
                         dir / "launch.out");
  const int code = launch.WaitFor(std::chrono::seconds(120));
  EXPECT_EQ(waitpid(busy.pid, nullptr, WNOHANG), 0) << "the busy loop ended before the mission did";
  kill(busy.pid, SIGKILL);
  busy.Wait();
  EXPECT_EQ(code, 1) << ReadFile(dir / "launch.out");  // the scene's 10 s end before the goal
  const std::string said = ReadFile(dir / "launch.out");
  EXPECT_EQ(said.find("other work holds CPU " + std::to_string(allowed[1]) + " (") != std::string::npos, held) << said;
  const std::string recorder = ReadFile(dir / "launch" / "logs" / "recorder.json");
  EXPECT_EQ(Figure(recorder, "pinned_cpus"), static_cast<double>(held ? allowed.size() - 1 : allowed.size()))
      << recorder;
  EXPECT_EQ(Figure(recorder, "periods"), 1000.0) << recorder;
  std::vector<int> used = allowed;
  if (held) used.erase(used.begin() + 1);
  ExpectPlacedOver(used, dir / "launch" / "logs");
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
  EXPECT_EQ(SharedMemoryFilesAddedSince(shm_before), std::set<std::string>{});
}

TEST(Lockstep, ACpuThatOtherWorkHoldsWhenTheMissionStartsIsLeftOut) {
  ExpectPinnedBesideABusyLoop(SCHED_OTHER, true, 61);
}

TEST(Lockstep, ACpuBusyWithSchedIdleWorkIsNotLeftOut) {
  ExpectPinnedBesideABusyLoop(SCHED_IDLE, false, 60);
}

// Waits, up to a minute, until a process's output says `text` (a launcher's progress line: the mission got so far).
void WaitUntilSaid(const fs::path& output, const std::string& text) {
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (ReadFile(output).find(text) == std::string::npos && std::chrono::steady_clock::now() < give_up) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

// Work that comes onto a CPU after a lockstep mission started, where the launcher's probe saw the CPUs free: pinned
// beside it, every tick waits for its time slice. Once the mission has run at under half its fastest rate for half
// a second, the launcher probes the CPUs again and moves every process off the one held. The 12-robot scene, for a
// mission long enough to run unloaded first (some 0.6 ms a tick, 4.5 s in all).
TEST(Lockstep, ACpuThatOtherWorkTakesAfterTheStartIsLeftOutOnceTheMissionSlows) {
  const std::vector<int> allowed = wire::AllowedCpus();
  if (allowed.size() < 2) GTEST_SKIP() << "one CPU to run on: none to leave out";
  const int domain = 55;
  const std::set<std::string> shm_before = SharedMemoryFiles();
  const fs::path dir = ScratchDirectory("lockstep_cpu_taken_later");
  Process launch = Start({Bin("caging-launch"), "--config", ConfigPath("paper_scene_12_robots.textproto"), "--out",
                          (dir / "launch").string(), "--domain", std::to_string(domain), "--mode", "lockstep",
                          "--agent", "fsm"},
                         dir / "launch.out");
  // 5 s of the mission's time recorded (500 ticks, some 0.3 s) before the loop starts.
  WaitUntilSaid(dir / "launch.out", "t=   5.00 s");
  Process busy;
  busy.pid = StartBusyLoop(allowed[1]);
  ASSERT_GE(busy.pid, 0);
  const auto loop_start = std::chrono::steady_clock::now();
  const int code = launch.WaitFor(std::chrono::seconds(180));
  const double with_the_loop = std::chrono::duration<double>(std::chrono::steady_clock::now() - loop_start).count();
  EXPECT_EQ(waitpid(busy.pid, nullptr, WNOHANG), 0) << "the busy loop ended before the mission did";
  kill(busy.pid, SIGKILL);
  busy.Wait();
  const std::string said = ReadFile(dir / "launch.out");
  EXPECT_EQ(code, 0) << said;
  EXPECT_NE(said.find("caging-launch: the mission slowed from "), std::string::npos) << said;
  EXPECT_NE(said.find("other work holds CPU " + std::to_string(allowed[1]) + " ("), std::string::npos) << said;
  const std::string recorder = ReadFile(dir / "launch" / "logs" / "recorder.json");
  EXPECT_EQ(Figure(recorder, "pinned_cpus"), static_cast<double>(allowed.size() - 1)) << recorder;
  std::vector<int> used = allowed;
  used.erase(used.begin() + 1);
  ExpectPlacedOver(used, dir / "launch" / "logs");
  // The rest of the mission (some 7000 ticks) on the one CPU took 8.8-9.0 s by hand, and 24-25 s left pinned beside
  // the loop (3.3-3.4 ms a tick, --pin-cpus on).
  EXPECT_LT(with_the_loop, 16.0) << said;
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
  EXPECT_EQ(SharedMemoryFilesAddedSince(shm_before), std::set<std::string>{});
}

// The other way round: work that held a CPU when a lockstep mission started, and ends soon after. The CPU left out
// at the start is probed again every second and taken back once free: every process is moved where the plan over
// both CPUs places it. The 12-robot scene, some 5 s of wall time on both CPUs, 9 s on one (by hand).
TEST(Lockstep, ACpuLeftOutAtTheStartIsTakenBackOnceTheWorkOnItEnds) {
  const std::vector<int> allowed = wire::AllowedCpus();
  if (allowed.size() < 2) GTEST_SKIP() << "one CPU to run on: none to leave out";
  const int domain = 54;
  const std::set<std::string> shm_before = SharedMemoryFiles();
  const fs::path dir = ScratchDirectory("lockstep_cpu_freed_later");
  Process busy;
  busy.pid = StartBusyLoop(allowed[1]);
  ASSERT_GE(busy.pid, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // spinning by then
  Process launch = Start({Bin("caging-launch"), "--config", ConfigPath("paper_scene_12_robots.textproto"), "--out",
                          (dir / "launch").string(), "--domain", std::to_string(domain), "--mode", "lockstep",
                          "--agent", "fsm"},
                         dir / "launch.out");
  // The loop ends once the mission runs: 5 s of the mission's time recorded.
  WaitUntilSaid(dir / "launch.out", "t=   5.00 s");
  kill(busy.pid, SIGKILL);
  busy.Wait();
  const int code = launch.WaitFor(std::chrono::seconds(180));
  const std::string said = ReadFile(dir / "launch.out");
  EXPECT_EQ(code, 0) << said;
  EXPECT_NE(said.find("other work holds CPU " + std::to_string(allowed[1]) + " ("), std::string::npos) << said;
  EXPECT_NE(said.find("caging-launch: the CPUs left out are free again: the processes are pinned to CPU "),
            std::string::npos)
      << said;
  const std::string recorder = ReadFile(dir / "launch" / "logs" / "recorder.json");
  EXPECT_EQ(Figure(recorder, "pinned_cpus"), static_cast<double>(allowed.size())) << recorder;
  ExpectPlacedOver(allowed, dir / "launch" / "logs");
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
  EXPECT_EQ(SharedMemoryFilesAddedSince(shm_before), std::set<std::string>{});
}

// Realtime runs are not deterministic (who waits for whom depends on the scheduler), and the DTMC's decisions
// follow the run's alphas, so the mission's verdict can differ from the lockstep run's: this test holds what the
// realtime mode promises (the scene's rate, no missed deadline, no rejected command, a command within its period
// of the state it answers, a clean end), and the mission to run to its end.
TEST(Realtime, RunsAtTheScenesRateAndCountsMissedDeadlines) {
  const int domain = 78;
  const fs::path dir = ScratchDirectory("realtime");
  // The short mission (kShortMission): some 21 s with the default agent.
  Process launch = Start({Bin("caging-launch"), "--config", EditedScene(dir, kShortMission).string(), "--out",
                          (dir / "out").string(), "--domain", std::to_string(domain), "--mode", "realtime", "--quiet"},
                         dir / "launch.out");
  const auto start = std::chrono::steady_clock::now();
  const int code = launch.WaitFor(std::chrono::seconds(180));
  EXPECT_TRUE(code == 0 || code == 1) << "0 or 1 is the mission's verdict; anything else a process failure\n"
                                      << ReadFile(dir / "launch.out");
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const std::string summary = ReadFile(dir / "out" / "summary.json");
  EXPECT_NE(summary.find("\"steps\": "), std::string::npos) << summary;
  // Wall-clock paced: the simulated time took at least as long to run.
  std::smatch m;
  ASSERT_TRUE(std::regex_search(summary, m, std::regex("\"sim_time_s\": ([0-9.]+)")));
  EXPECT_GE(wall, 0.95 * std::stod(m[1].str()));
  // A DEADLINE (five periods) is missed only when a process stalls for 50 ms. On an idle machine that does not
  // happen; on a busy shared 2-core machine a few stalls do, each counted. The bound allows those few and still
  // fails a process that falls silent for longer or often.
  const double priority = HostGrantsRealtimePriority() ? 20.0 : 0.0;
  for (const char* who : {"coordinator", "environment", "robot-0", "robot-1", "robot-2"}) {
    const std::string figures = ReadFile(dir / "out" / "logs" / (std::string(who) + ".json"));
    const double misses = Figure(figures, "deadline_misses");
    ASSERT_FALSE(std::isnan(misses)) << who << " reported no deadline_misses: " << figures;
    EXPECT_LE(misses, 12.0) << who << " missed more than 12 deadlines: " << figures;
    // The launcher's default: round-robin realtime scheduling at priority 20, or the normal scheduler (0), which
    // the process falls back to, saying so, where this host refuses it.
    EXPECT_EQ(Figure(figures, "realtime_priority"), priority) << who << ": " << figures;
    EXPECT_EQ(Figure(figures, "cpu"), -1.0) << "a realtime mission is not pinned unless asked: " << figures;
  }
  for (const char* robot : {"robot-0", "robot-1", "robot-2"}) {
    const std::string figures = ReadFile(dir / "out" / "logs" / (std::string(robot) + ".json"));
    EXPECT_EQ(Figure(figures, "commands_rejected"), 0.0) << figures;
    const double p50 = Figure(figures, "latency_state_to_command_us_p50");
    EXPECT_GT(p50, 0.0) << figures;
    EXPECT_LT(p50, 10000.0) << "the command computed from a state should arrive within its period: " << figures;
    // Its three legs, each a part of the whole (a stamp missed or of another clock would show as 0, negative or
    // beyond the whole).
    for (const char* leg : {"state_to_measurement", "measurement_to_command", "command_to_applied"}) {
      const double leg_p50 = Figure(figures, std::string("latency_") + leg + "_us_p50");
      EXPECT_GT(leg_p50, 0.0) << leg << ": " << figures;
      EXPECT_LT(leg_p50, Figure(figures, "latency_state_to_command_us_p99")) << leg << ": " << figures;
    }
  }
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
}

// The environment alone in realtime, driven by this test as the three robots, the coordinator and the recorder:
// robot 2's state that missed its period (it came after the environment gave up on it, 0.4 of the way through)
// is not taken as the next period's. The environment waits for robot 2's state of the next period instead of
// measuring as soon as the others' are in, which would keep robot 2 a period behind from then on.
TEST(Realtime, AStateThatMissedItsPeriodIsNotTakenAsTheNextOnes) {
  const int domain = 87;
  const fs::path dir = ScratchDirectory("late_state");
  const Scene scene = LoadScene(ConfigPath("paper_scene.textproto"));
  dds::Bus bus("test-team", TestBusOptions(domain));
  dds::Writer<msg::AnnouncePubSubType> announce(bus, wire::kAnnounceTopic, "announce");
  for (int i = 0; i < 3; ++i) wire::Announce(announce, replication::ParticipantId::Robot(i), scene.digest);
  wire::Announce(announce, replication::ParticipantId{replication::Role::kCoordinator, 1}, scene.digest);
  wire::Announce(announce, replication::ParticipantId{replication::Role::kRecorder, 0}, scene.digest);
  dds::Writer<msg::RobotStatePubSubType> states(bus, wire::kRobotStateTopic, caging::dds::ControlProfile(wire::Mode::kRealtime));
  dds::Writer<msg::MissionEndPubSubType> mission_end(bus, wire::kMissionEndTopic, "announce");
  dds::Reader<msg::TeamMeasurementPubSubType> measurements(bus, wire::kEnvironmentTopic, "control");
  Process environment = Start({Bin("caging-environment"), "--config", ConfigPath("paper_scene.textproto"), "--mode",
                               "realtime", "--domain", std::to_string(domain)},
                              dir / "environment.out");
  const auto wait_start = std::chrono::steady_clock::now();
  while ((states.matched() < 1 || mission_end.matched() < 1) &&
         std::chrono::steady_clock::now() - wait_start < std::chrono::seconds(30)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_GE(states.matched(), 1) << ReadFile(dir / "environment.out");

  // The environment's periods begin on multiples of dt of the steady clock, as this test's do.
  using Clock = std::chrono::steady_clock;
  const auto dt = std::chrono::nanoseconds(static_cast<long long>(std::llround(scene.dt_s * 1e9)));
  TeamState team(3);
  for (int i = 0; i < 3; ++i) team.q.segment<3>(3 * i) = scene.robot_start[i];
  // Robot i's state of `tick`, sent `after` the boundary of the period; returns how late after it it went out.
  auto send = [&](int robot, std::uint64_t tick, Clock::time_point boundary, std::chrono::microseconds after) {
    std::this_thread::sleep_until(boundary + after);
    msg::RobotState s = wire::ToMessage(robot, tick, team, Eigen::Vector3d::Zero(), wire::NowNs());
    states.Write(s);
    return Clock::now() - boundary;
  };
  auto next_boundary = [&] { return Clock::time_point((Clock::now().time_since_epoch() / dt + 1) * dt); };
  std::uint64_t tick = 0;
  auto on_time_period = [&] {
    const auto boundary = next_boundary();
    for (int i = 0; i < 3; ++i) send(i, tick, boundary, std::chrono::microseconds(500));
    ++tick;
  };
  // Robot 2 sends `late_by` after the boundary; the others 0.5 ms after it. False if this test itself was late.
  auto period_with_robot_2_at = [&](std::chrono::microseconds late_by) {
    const auto boundary = next_boundary();
    bool on_time = send(0, tick, boundary, std::chrono::microseconds(500)) < std::chrono::microseconds(1500);
    on_time = send(1, tick, boundary, std::chrono::microseconds(500)) < std::chrono::microseconds(1500) && on_time;
    on_time = send(2, tick, boundary, late_by) < late_by + std::chrono::microseconds(1000) && on_time;
    ++tick;
    return on_time;
  };
  // The measurement made with robot 0's state of `tick`: which state of robot 2 it was made with.
  std::map<std::uint64_t, std::uint64_t> robot_2_tick_with;
  auto take_measurements = [&] {
    std::lock_guard<std::mutex> lock(bus.mutex());
    for (auto& q = measurements.queue(); !q.empty(); q.pop_front()) {
      if (q.front().states().size() == 3) robot_2_tick_with[q.front().states()[0].tick()] = q.front().states()[2].tick();
    }
  };
  // A few tries: this test is a normal process on a shared host, and a try counts only when its own sends and
  // the environment's give-up were on time (robot 2's late state measured with the one before).
  int tries_that_count = 0;
  for (int attempt = 0; attempt < 5 && tries_that_count == 0; ++attempt) {
    for (int k = 0; k < 20; ++k) on_time_period();
    const std::uint64_t missed = tick;
    const bool sent_on_time = period_with_robot_2_at(std::chrono::microseconds(7000)) &&  // after the give-up at 4 ms
                              period_with_robot_2_at(std::chrono::microseconds(2500));
    for (int k = 0; k < 3; ++k) on_time_period();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    take_measurements();
    ASSERT_TRUE(robot_2_tick_with.count(missed) && robot_2_tick_with.count(missed + 1)) << ReadFile(dir / "environment.out");
    if (!sent_on_time || robot_2_tick_with[missed] != missed - 1) continue;
    ++tries_that_count;
    EXPECT_EQ(robot_2_tick_with[missed + 1], missed + 1)
        << "the environment measured the period after robot 2's late state with that state";
  }
  EXPECT_EQ(tries_that_count, 1) << "no try was on time";
  msg::MissionEnd end;
  mission_end.Write(end);
  EXPECT_EQ(environment.WaitFor(std::chrono::seconds(15)), 0) << ReadFile(dir / "environment.out");
}

TEST(Shutdown, InterruptStopsEveryProcessAndLeavesNoSharedMemory) {
  const int domain = 72;
  const std::set<std::string> shm_before = SharedMemoryFiles();
  const fs::path dir = ScratchDirectory("interrupt");
  Process launch = Start({Bin("caging-launch"), "--config", ConfigPath("paper_scene.textproto"), "--out",
                          (dir / "out").string(), "--domain", std::to_string(domain)},
                         dir / "launch.out");
  // Wait until the mission is under way (the first progress line: the recorder has the first periods; the whole
  // lockstep mission takes about 2 s), then Ctrl-C at once.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (ReadFile(dir / "launch.out").find("phase=") == std::string::npos && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ASSERT_EQ(ProcessesOnDomain(domain).size(), 6u) << "launcher, coordinator, environment and three robots";
  kill(launch.pid, SIGINT);
  EXPECT_EQ(launch.WaitFor(std::chrono::seconds(15)), 3);
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
  EXPECT_EQ(SharedMemoryFilesAddedSince(shm_before), std::set<std::string>{});
  const std::string summary = ReadFile(dir / "out" / "summary.json");
  EXPECT_NE(summary.find("\"failures\": [\"interrupted\", \"the verdict covers only the "), std::string::npos)
      << summary;
  EXPECT_NE(summary.find("\"success\": false"), std::string::npos);
  // The verdict is of the periods recorded, and judges nothing of the final state it never saw.
  const std::string steps = ReadFile(dir / "out" / "steps.csv");
  const long rows = std::count(steps.begin(), steps.end(), '\n') - 1;
  EXPECT_NE(summary.find("\"recorded_steps\": " + std::to_string(rows) + ","), std::string::npos) << summary;
  EXPECT_NE(summary.find("\"final_object_error_m\": null"), std::string::npos) << summary;
  EXPECT_EQ(summary.find("not at its goal"), std::string::npos) << summary;
}

TEST(Shutdown, AKilledLauncherTakesEveryProcessItStartedWithIt) {
  // kill -9 of caging-launch mid-mission, hot standbys running: the kernel asks each of its processes to stop
  // (their parent-death signal), they stop within some periods, the last of them removes the launcher's shared
  // memory, and the domain is free for the next mission.
  const int domain = 91;
  const std::set<std::string> shm_before = SharedMemoryFiles();
  const fs::path dir = ScratchDirectory("killed_launcher");
  Process launch = Start({Bin("caging-launch"), "--config", ConfigPath("paper_scene.textproto"), "--out",
                          (dir / "out").string(), "--domain", std::to_string(domain), "--mode", "realtime",
                          "--standby"},
                         dir / "launch.out");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (ReadFile(dir / "launch.out").find("phase=") == std::string::npos &&
         std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(ProcessesOnDomain(domain).size(), 8u) << "launcher, coordinator and environment with their standbys, "
                                                     "three robots";
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  kill(launch.pid, SIGKILL);
  launch.Wait();
  const auto killed = std::chrono::steady_clock::now();
  while (!ProcessesOnDomain(domain).empty() && std::chrono::steady_clock::now() - killed < std::chrono::seconds(5)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const double took_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - killed).count();
  EXPECT_TRUE(ProcessesOnDomain(domain).empty()) << "still running 5 s after the launcher was killed";
  EXPECT_LT(took_s, 1.0) << "the mission's processes took " << took_s << " s to stop";
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the last one's clean-up, after it left /proc
  EXPECT_EQ(SharedMemoryFilesAddedSince(shm_before), std::set<std::string>{});
  for (const char* who : {"coordinator", "environment", "robot-0"}) {
    EXPECT_NE(ReadFile(dir / "out" / "logs" / (std::string(who) + ".log")).find("the launcher (pid "),
              std::string::npos)
        << who;
  }
  // The next mission on that domain runs as if nothing happened.
  Process next = Start({Bin("caging-launch"), "--config", ConfigPath("paper_scene.textproto"), "--out",
                        (dir / "next").string(), "--domain", std::to_string(domain), "--quiet"},
                       dir / "next.out");
  EXPECT_EQ(next.WaitFor(std::chrono::seconds(120)), 0) << ReadFile(dir / "next.out");
  std::cout << "the mission's processes stopped " << took_s << " s after their launcher was killed\n";
}

// Every program prints its flags, each with what it is for, and exits with 0, starting nothing.
TEST(Help, EveryProgramListsItsFlags) {
  const fs::path dir = ScratchDirectory("help");
  for (const auto& [program, flag] : std::vector<std::pair<std::string, std::string>>{
           {"caging-sim", "--agent NAME"}, {"caging-experiment", "--faults LIST"}, {"caging-robot", "--id K"},
           {"caging-environment", "--replica R"}, {"caging-coordinator", "--standby"}, {"caging-launch", "--fault SPEC"},
           {"caging-monitor", "--json"}, {"caging-fault", "--fault SPEC"}, {"caging-replay", "--rate R"},
           {"caging-pingpong", "--role"}}) {
    Process p = Start({Bin(program), "--help"}, dir / (program + ".out"));
    EXPECT_EQ(p.WaitFor(std::chrono::seconds(10)), 0) << program << ": " << ReadFile(dir / (program + ".out"));
    const std::string help = ReadFile(dir / (program + ".out"));
    EXPECT_NE(help.find(flag), std::string::npos) << program << ": " << help;
    EXPECT_NE(help.find("--help"), std::string::npos) << program << ": " << help;
  }
}

TEST(BadInput, RobotWithAnIdNotInTheSceneIsRefused) {
  const fs::path dir = ScratchDirectory("bad_id");
  ExpectRefused({Bin("caging-robot"), "--id", "7", "--config", ConfigPath("paper_scene.textproto"), "--domain", "73"},
                dir / "robot.out", "--id 7: the scene has robots 0..2");
}

TEST(BadInput, ACpuTheProcessMayNotRunOnIsRefused) {
  const fs::path dir = ScratchDirectory("bad_cpu");
  const std::string scene = ConfigPath("paper_scene.textproto");
  ExpectRefused({Bin("caging-robot"), "--id", "0", "--config", scene, "--domain", "70", "--cpu", "1000"},
                dir / "robot.out", "--cpu 1000: this process may not run on that CPU");
  ExpectRefused({Bin("caging-environment"), "--config", scene, "--domain", "70", "--cpu", "5000"},
                dir / "environment.out", "--cpu must lie in [0, 1023], got 5000");
  ExpectRefused({Bin("caging-launch"), "--config", scene, "--out", (dir / "out").string(), "--domain", "70",
                 "--pin-cpus", "sometimes"},
                dir / "launch.out", "--pin-cpus must be 'auto', 'on' or 'off', got 'sometimes'");
  EXPECT_FALSE(fs::exists(dir / "out")) << "a refused launch writes nothing";
  EXPECT_TRUE(ProcessesOnDomain(70).empty());
}

TEST(BadInput, AnUnknownSchedulerOrCpuIdleOrBatchAtARealtimePriorityIsRefused) {
  const fs::path dir = ScratchDirectory("bad_scheduler");
  const std::string scene = ConfigPath("paper_scene.textproto");
  ExpectRefused({Bin("caging-robot"), "--id", "0", "--config", scene, "--domain", "70", "--scheduler", "fifo"},
                dir / "robot.out", "--scheduler must be 'normal' or 'batch', got 'fifo'");
  ExpectRefused({Bin("caging-coordinator"), "--config", scene, "--domain", "70", "--mode", "realtime", "--scheduler",
                 "batch", "--realtime-priority", "10"},
                dir / "coordinator.out", "--scheduler batch and --realtime-priority exclude each other");
  ExpectRefused({Bin("caging-launch"), "--config", scene, "--out", (dir / "run").string(), "--domain", "70",
                 "--cpu-idle", "sometimes"},
                dir / "launch.out", "--cpu-idle must be 'poll' or 'halt', got 'sometimes'");
  EXPECT_FALSE(fs::exists(dir / "run")) << "nothing is written on bad input";
  EXPECT_TRUE(ProcessesOnDomain(70).empty());
}

TEST(BadInput, SecondProcessForTheSameRobotIsRefused) {
  const int domain = 74;
  const fs::path dir = ScratchDirectory("duplicate");
  Process first = Start({Bin("caging-robot"), "--id", "1", "--config", ConfigPath("paper_scene.textproto"), "--domain",
                         std::to_string(domain)},
                        dir / "first.out");
  std::this_thread::sleep_for(std::chrono::seconds(1));
  Process second = Start({Bin("caging-robot"), "--id", "1", "--config", ConfigPath("paper_scene.textproto"), "--domain",
                          std::to_string(domain)},
                         dir / "second.out");
  EXPECT_EQ(second.WaitFor(std::chrono::seconds(15)), 2);
  EXPECT_NE(ReadFile(dir / "second.out").find("robot 1 is already running (pid " + std::to_string(first.pid) + ")"),
            std::string::npos)
      << ReadFile(dir / "second.out");
  kill(first.pid, SIGTERM);
  first.WaitFor(std::chrono::seconds(10));
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
}

TEST(BadInput, CoordinatorRefusesAParticipantWithAnotherConfig) {
  const int domain = 75;
  const fs::path dir = ScratchDirectory("digest");
  // The same scene with one number changed: the environment's digest differs.
  const fs::path other = EditedScene(dir, "mass_kg: 2.0", "mass_kg: 2.5");
  const std::string d = std::to_string(domain);
  Process coordinator =
      Start({Bin("caging-coordinator"), "--config", ConfigPath("paper_scene.textproto"), "--domain", d}, dir / "c.out");
  Process environment = Start({Bin("caging-environment"), "--config", other.string(), "--domain", d}, dir / "e.out");
  EXPECT_EQ(coordinator.WaitFor(std::chrono::seconds(20)), 2) << ReadFile(dir / "c.out");
  EXPECT_NE(ReadFile(dir / "c.out").find("environment loaded another scene"), std::string::npos) << ReadFile(dir / "c.out");
  kill(environment.pid, SIGTERM);
  environment.WaitFor(std::chrono::seconds(10));
}

// A robot on its own, driven by this test as environment, coordinator and recorder: a command carrying a NaN in
// another robot's torques or contact force, one for a team of another size, one from an unexpected coordinator
// and one for a stale tick are rejected and counted, never applied. The valid one is applied with the contact
// force it carries.
TEST(BadInput, RobotRejectsBadCommandsAndAppliesOnlyTheValidOne) {
  const int domain = 76;
  const fs::path dir = ScratchDirectory("bad_commands");
  const Scene scene = LoadScene(ConfigPath("paper_scene.textproto"));
  const dds::BusOptions options = TestBusOptions(domain);
  dds::Bus bus("test-driver", options);
  // This participant stands for the environment and the recorder, the readers of the robot's state.
  dds::Writer<msg::AnnouncePubSubType> announce(bus, wire::kAnnounceTopic, "announce");
  wire::Announce(announce, replication::ParticipantId{replication::Role::kRecorder, 0}, scene.digest);
  dds::Reader<msg::RobotStatePubSubType> states(bus, wire::kRobotStateTopic, "control");
  // A reader that is not the environment's (a monitor's) does not count: a state sent before the environment
  // reads it would be lost to it.
  dds::Bus monitor("test-monitor", options);
  dds::Reader<msg::RobotStatePubSubType> monitor_states(monitor, wire::kRobotStateTopic, "control");
  dds::Writer<msg::TeamCommandPubSubType> commands(bus, wire::kCommandTopic, "control");
  Process robot = Start({Bin("caging-robot"), "--id", "0", "--config", ConfigPath("paper_scene.textproto"), "--domain",
                         std::to_string(domain), "--stats", (dir / "robot.json").string()},
                        dir / "robot.out");
  auto next_state = [&](std::uint64_t tick) {
    std::optional<msg::RobotState> got;
    bus.WaitUntil(
        [&] {
          for (auto& q = states.queue(); !q.empty(); q.pop_front()) {
            if (q.front().tick() == tick) got = q.front();
          }
          return got.has_value();
        },
        std::chrono::seconds(20));
    return got;
  };
  std::this_thread::sleep_for(std::chrono::seconds(1));
  {
    std::lock_guard<std::mutex> lock(bus.mutex());
    EXPECT_TRUE(states.queue().empty()) << "the robot started without the environment";
  }
  wire::Announce(announce, replication::ParticipantId{replication::Role::kEnvironment, 1}, scene.digest);
  const auto first = next_state(0);
  ASSERT_TRUE(first) << ReadFile(dir / "robot.out");
  while (commands.matched() < 1) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const int robots = scene.robots();
  // Robot 0 is told `torque` and pushed by (10, -5) N, the others `others` and `others_pushed`.
  auto command = [&](std::uint64_t tick, std::uint32_t coordinator, double torque, double others, int team,
                     bool finished = false, double others_pushed = 0.0, std::uint32_t term = 2) {
    msg::TeamCommand c;
    c.finished(finished);
    c.tick(tick);
    c.coordinator_id(coordinator);
    c.coordinator_term(term);
    c.wheel_torques(std::vector<double>(3 * team, others));
    c.wheel_torques()[0] = torque;
    c.wheel_torques()[2] = -torque;
    c.state_stamps_ns(std::vector<std::uint64_t>(team, first->stamp_ns()));
    Eigen::VectorXd contact = Eigen::VectorXd::Constant(3 * team, others_pushed);
    contact.head<2>() = Eigen::Vector2d(10, -5);
    wire::SetWorld(ObjectState{scene.object_start, Eigen::Vector2d::Zero()}, contact, &c);
    commands.Write(c);
  };
  // Which commands a robot takes is its node's (tests/unit/nodes/test_robot_node.cc, every case); over the wire,
  // one rejected, the valid one applied, and the end taken from its coordinator only.
  command(0, 1, 0.5, std::nan(""), robots);  // not finite
  command(0, 1, 0.25, 0.0, robots);          // the valid one
  const auto second = next_state(1);
  ASSERT_TRUE(second) << ReadFile(dir / "robot.out");
  EXPECT_EQ(second->applied_wheel_torques()[0], 0.25);
  EXPECT_EQ(second->applied_wheel_torques()[2], -0.25);
  // Exactly the valid command's torques and contact force over the period, from where the robot started.
  Eigen::Vector3d q = scene.robot_start[0], qdot = Eigen::Vector3d::Zero();
  AdvanceRobot(RobotinoModel(scene.robot), scene.dt_s, scene.contact.substeps, Eigen::Vector3d(0.25, 0, -0.25),
               Eigen::Vector2d(10, -5), q, qdot);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(second->q()[k], q(k)) << k;
    EXPECT_EQ(second->qdot()[k], qdot(k)) << k;
  }
  command(1, 9, 0.0, 0.0, robots, true);  // the end, from another coordinator: rejected
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  int status = 0;
  EXPECT_EQ(waitpid(robot.pid, &status, WNOHANG), 0) << "ended by an unexpected coordinator";
  command(7, 1, 0.0, 0.0, robots, true);  // the end, for whatever tick: the robot stops
  EXPECT_EQ(robot.WaitFor(std::chrono::seconds(15)), 0) << ReadFile(dir / "robot.out");
  const std::string figures = ReadFile(dir / "robot.json");
  EXPECT_EQ(Figure(figures, "commands_rejected"), 2.0) << figures;
  const std::string log = ReadFile(dir / "robot.out");
  EXPECT_NE(log.find("from coordinator 1: not finite"), std::string::npos) << log;
  EXPECT_NE(log.find("from an unexpected coordinator"), std::string::npos) << log;
}

// An environment on its own, driven by this test as the robots, the coordinator and the recorder: the robots'
// states say they follow coordinator 2 of term 2, which took over from coordinator 1. The end of the mission from
// coordinator 1 (term 1), replaced while it was away, is ignored and the environment measures on; the end from
// coordinator 2 ends it.
TEST(BadInput, EnvironmentTakesTheEndOnlyFromACoordinatorNotBehindTheOneTheRobotsFollow) {
  const int domain = 67;
  const fs::path dir = ScratchDirectory("stale_end");
  const Scene scene = LoadScene(ConfigPath("paper_scene.textproto"));
  dds::Bus bus("test-driver", TestBusOptions(domain));
  dds::Writer<msg::AnnouncePubSubType> announce(bus, wire::kAnnounceTopic, "announce");
  dds::Reader<msg::TeamMeasurementPubSubType> measurements(bus, wire::kEnvironmentTopic, "control");
  dds::Writer<msg::RobotStatePubSubType> states(bus, wire::kRobotStateTopic, "control");
  dds::Writer<msg::MissionEndPubSubType> mission_end(bus, wire::kMissionEndTopic, "announce");
  wire::Announce(announce, replication::ParticipantId{replication::Role::kCoordinator, 1}, scene.digest);
  wire::Announce(announce, replication::ParticipantId{replication::Role::kRecorder, 0}, scene.digest);
  Process environment = Start({Bin("caging-environment"), "--config", ConfigPath("paper_scene.textproto"), "--domain",
                               std::to_string(domain)},
                              dir / "environment.out");
  while (states.matched() < 1) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  TeamState team(scene.robots());
  for (int i = 0; i < scene.robots(); ++i) team.q.segment<3>(3 * i) = scene.robot_start[static_cast<size_t>(i)];
  auto send_states = [&](std::uint64_t tick) {
    for (int i = 0; i < scene.robots(); ++i) {
      msg::RobotState state = wire::ToMessage(i, tick, team, Eigen::Vector3d::Zero(), wire::NowNs());
      state.coordinator_id(2);
      state.coordinator_term(2);
      states.Write(state);
    }
  };
  auto measurement_of = [&](std::uint64_t tick) {
    bool got = false;
    bus.WaitUntil(
        [&] {
          for (auto& q = measurements.queue(); !q.empty(); q.pop_front()) got = got || q.front().tick() == tick;
          return got;
        },
        std::chrono::seconds(20));
    return got;
  };
  auto end_from = [&](std::uint32_t coordinator, std::uint32_t term) {
    msg::MissionEnd end;
    end.tick(1);
    end.coordinator_id(coordinator);
    end.coordinator_term(term);
    mission_end.Write(end);
  };
  send_states(0);
  ASSERT_TRUE(measurement_of(0)) << ReadFile(dir / "environment.out");
  end_from(1, 1);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  send_states(1);
  EXPECT_TRUE(measurement_of(1)) << "ended by a replaced coordinator: " << ReadFile(dir / "environment.out");
  end_from(2, 2);
  EXPECT_EQ(environment.WaitFor(std::chrono::seconds(15)), 0) << ReadFile(dir / "environment.out");
  EXPECT_NE(ReadFile(dir / "environment.out")
                .find("ignored the end of the mission from coordinator 1 (term 1): the robots follow coordinator 2 "
                      "(term 2)"),
            std::string::npos)
      << ReadFile(dir / "environment.out");
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
}

// caging-monitor --json watching a realtime mission of 15 simulated seconds (still running while the monitor
// watches, then out of time: the verdict "not finished", the processes ending cleanly); the monitor's report.
std::string MonitorReportOfARunningMission(int domain, const fs::path& dir, const std::vector<std::string>& extra) {
  const fs::path scene = EditedScene(dir, "max_sim_time_s: 120", "max_sim_time_s: 15");
  std::vector<std::string> args = {Bin("caging-launch"), "--config", scene.string(), "--out", (dir / "out").string(),
                                   "--domain", std::to_string(domain), "--mode", "realtime", "--quiet"};
  args.insert(args.end(), extra.begin(), extra.end());
  Process launch = Start(args, dir / "launch.out");
  std::this_thread::sleep_for(std::chrono::seconds(4));
  // Long enough for discovery to see every participant even on a busy machine.
  Process monitor = Start({Bin("caging-monitor"), "--domain", std::to_string(domain), "--json", "--duration", "3"},
                          dir / "monitor.out");
  EXPECT_EQ(monitor.WaitFor(std::chrono::seconds(20)), 0);
  EXPECT_EQ(launch.WaitFor(std::chrono::seconds(60)), 1) << ReadFile(dir / "launch.out");
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
  return ReadFile(dir / "monitor.out");
}

TEST(Monitor, JsonReportsEveryParticipantAndThePhase) {
  const std::string report = MonitorReportOfARunningMission(77, ScratchDirectory("monitor"), {});
  for (const char* who : {"coordinator", "environment", "recorder", "robot-0", "robot-1", "robot-2"}) {
    EXPECT_TRUE(std::regex_search(report, std::regex(std::string("\\{\"name\": \"") + who + "\", \"alive\": true")))
        << who << " in " << report;
  }
  EXPECT_TRUE(std::regex_search(report, std::regex("\"phase\": \"[a-z]+\", \"alpha\": [0-9.e-]+"))) << report;
  EXPECT_NE(report.find("\"coordinator\": 1, \"coordinator_term\": 1,"), std::string::npos) << report;
  EXPECT_TRUE(std::regex_search(report, std::regex("\"caging/robot_state\": \\{\"samples\": [1-9]"))) << report;
  EXPECT_NE(report.find("\"statistics_topics\": {}"), std::string::npos) << "off in the profile file: " << report;
}

// Fast DDS's statistics topics switched on from the profile file, as an operator would (the property the file's
// comment gives, in a copy passed with --profiles): every participant of the mission publishes them, and the
// monitor lists them with their writers.
TEST(Monitor, ListsTheStatisticsTopicsTheProfileFileSwitchesOn) {
  const fs::path dir = ScratchDirectory("monitor_statistics");
  std::string profiles = ReadFile(dds::DefaultProfilesFile());
  const std::string anchor = "<participant profile_name=\"caging_shm\">\n      <rtps>\n";
  const size_t at = profiles.find(anchor);
  ASSERT_NE(at, std::string::npos) << "the caging_shm profile's <rtps> is not where the test looks for it";
  profiles.insert(at + anchor.size(),
                  "<propertiesPolicy><properties><property><name>fastdds.statistics</name>"
                  "<value>HISTORY_LATENCY_TOPIC;PUBLICATION_THROUGHPUT_TOPIC</value>"
                  "</property></properties></propertiesPolicy>\n");
  const fs::path profiles_file = dir / "profiles.xml";
  std::ofstream(profiles_file) << profiles;
  const std::string report = MonitorReportOfARunningMission(87, dir, {"--profiles", profiles_file.string()});
  // Six participants: the coordinator, the environment, three robots and the recorder; one writer each per topic.
  for (const char* topic : {"_fastdds_statistics_history2history_latency", "_fastdds_statistics_publication_throughput"}) {
    EXPECT_NE(report.find(std::string("\"") + topic + "\": 6"), std::string::npos) << topic << " in " << report;
  }
  EXPECT_EQ(report.find("_fastdds_statistics_network_latency"), std::string::npos) << "not switched on: " << report;
}

// Discovery through a Fast DDS Discovery Server instead of multicast and unicast peers: every process a client of
// it (--discovery-server), as across hosts where multicast does not reach.
TEST(DiscoveryServer, LockstepMissionDiscoversThroughTheServer) {
  const int domain = 79;
  const std::set<std::string> shm_before = SharedMemoryFiles();
  const fs::path dir = ScratchDirectory("discovery_server");
  Process server = Start({"/usr/bin/fast-discovery-server", "-i", "0", "-l", "127.0.0.1", "-p", "11911"},
                         dir / "server.out");
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  Process launch = Start({Bin("caging-launch"), "--config", ConfigPath("paper_scene.textproto"), "--out",
                          (dir / "out").string(), "--domain", std::to_string(domain), "--discovery-server",
                          "127.0.0.1:11911", "--quiet"},
                         dir / "launch.out");
  EXPECT_EQ(launch.WaitFor(std::chrono::seconds(120)), 0) << ReadFile(dir / "launch.out");
  EXPECT_NE(ReadFile(dir / "out" / "summary.json").find("\"success\": true"), std::string::npos);
  kill(server.pid, SIGINT);  // the 2.9.1 server stops on SIGINT only
  EXPECT_EQ(server.WaitFor(std::chrono::seconds(10)), 0) << ReadFile(dir / "server.out");
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
  EXPECT_EQ(SharedMemoryFilesAddedSince(shm_before), std::set<std::string>{});
}

// The link between TwoHosts down for 0.2 s in every 0.5 s until the recorder has ended, or `max_cuts` times: the
// cuts made.
int FlapTheLinkUntilTheRecorderEnds(TwoHosts& hosts, Process& recorder, int max_cuts) {
  int cuts = 0;
  for (; cuts < max_cuts && !recorder.Ended(); ++cuts) {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    EXPECT_TRUE(hosts.CutLink());
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    EXPECT_TRUE(hosts.RestoreLink());
  }
  return cuts;
}

// Across two hosts (TwoHosts: network namespaces joined by a link), the processes started by hand: a lockstep
// mission gives caging-sim's log byte for byte, as on one host. `discovery_server`: every process a client of a
// server on host 0's address rather than discovering by multicast. `flapping`: the link goes down for 0.2 s in every
// 0.5 s while the mission runs; what was lost is sent again, and a tick waits for it.
void ExpectLockstepAcrossTwoHostsEqualsCagingSim(int domain, const std::string& name, bool discovery_server,
                                                 bool flapping) {
  const fs::path dir = ScratchDirectory(name);
  TwoHosts hosts(dir);
  if (!hosts.available()) {
    GTEST_SKIP() << "no two hosts here: " << hosts.why_not();
  }
  RunCagingSim(dir);
  if (::testing::Test::HasFatalFailure()) return;
  HandStartedFlags flags;
  std::optional<Process> server;
  if (discovery_server) {
    const std::string port = "11913";
    server.emplace(Start(hosts.On(0, {"/usr/bin/fast-discovery-server", "-i", "0", "-l", TwoHosts::Address(0), "-p", port}),
                         dir / "server.out"));
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    flags.every = {"--discovery-server", TwoHosts::Address(0) + ":" + port};
  }
  int cuts = 0;
  const int code = RunAcrossTwoHosts(hosts, domain, dir, flags, [&](Process& recorder) {
    if (flapping) cuts = FlapTheLinkUntilTheRecorderEnds(hosts, recorder, 60);
  });
  ASSERT_EQ(code, 0) << ReadFile(dir / "recorder.log") << ReadFile(dir / "coordinator.log");
  const std::string sim_log = ReadFile(dir / "sim" / "steps.csv"), hosts_log = ReadFile(dir / "out" / "steps.csv");
  ASSERT_GT(sim_log.size(), 1000u);
  EXPECT_TRUE(sim_log == hosts_log) << "the log across two hosts differs from caging-sim's";
  EXPECT_EQ(WithoutWallTime(ReadFile(dir / "sim" / "summary.json")), WithoutWallTime(ReadFile(dir / "out" / "summary.json")));
  // A mission of some 1.5 s takes 3.5-4 s over such a link: it was cut 7-8 times.
  if (flapping) {
    EXPECT_GE(cuts, 3);
  }
  for (int i = 0; i < 3; ++i) {
    const std::string figures = ReadFile(dir / "out" / "logs" / ("robot-" + std::to_string(i) + ".json"));
    EXPECT_EQ(Figure(figures, "commands_rejected"), 0.0) << figures;
  }
  if (server) {
    kill(server->pid, SIGINT);  // the 2.9.1 server stops on SIGINT only
    EXPECT_EQ(server->WaitFor(std::chrono::seconds(10)), 0) << ReadFile(dir / "server.out");
  }
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
}

TEST(TwoHosts, LockstepMissionAcrossALinkEqualsTheOneProcessSimulator) {
  ExpectLockstepAcrossTwoHostsEqualsCagingSim(57, "two_hosts", false, false);
}

TEST(TwoHosts, LockstepMissionThroughADiscoveryServerOnTheOtherHostEqualsTheOneProcessSimulator) {
  ExpectLockstepAcrossTwoHostsEqualsCagingSim(58, "two_hosts_discovery_server", true, false);
}

TEST(TwoHosts, LockstepMissionOverALinkThatKeepsGoingDownEqualsTheOneProcessSimulator) {
  ExpectLockstepAcrossTwoHostsEqualsCagingSim(59, "two_hosts_flapping", false, true);
}

// The same link, with the recorder across it, beside the robots. A lockstep tick does not wait for the recorder, so
// the writers move on past a sample the link lost it, and their history (the last 8) no longer has it when it is
// asked for again: such a mission usually loses one. The recorder says so once the mission's end has come and no
// period has for 2 s, exit code 3, rather than wait for ever. Either way its log never differs from caging-sim's
// as far as it goes.
TEST(TwoHosts, ALockstepRecorderAcrossALinkThatKeepsGoingDownSaysWhatItLostRatherThanWaitForever) {
  const int domain = 56;
  const fs::path dir = ScratchDirectory("two_hosts_flapping_recorder");
  TwoHosts hosts(dir);
  if (!hosts.available()) {
    GTEST_SKIP() << "no two hosts here: " << hosts.why_not();
  }
  RunCagingSim(dir);
  if (::testing::Test::HasFatalFailure()) return;
  HandStartedFlags flags;
  flags.recorder_host = 1;
  bool ended = false;
  const int code = RunAcrossTwoHosts(hosts, domain, dir, flags, [&](Process& recorder) {
    // The mission takes some 6 s over this link; the recorder ends 2 s after it.
    FlapTheLinkUntilTheRecorderEnds(hosts, recorder, 60);
    ended = recorder.Ended();
  });
  EXPECT_TRUE(ended) << "the recorder was still waiting 30 s on";
  const std::string summary = ReadFile(dir / "out" / "summary.json");
  if (code != 0) {
    EXPECT_EQ(code, 3) << summary;
    EXPECT_NE(summary.find(", but the recorder has periods up to "), std::string::npos) << summary;
    EXPECT_NE(summary.find("a sample it needed never came"), std::string::npos) << summary;
    EXPECT_NE(summary.find("\"the verdict covers only the "), std::string::npos) << summary;
    EXPECT_EQ(summary.find("not at its goal"), std::string::npos) << summary;
  }
  // The link may take the very first period's sample: then the log is its header alone.
  const std::string sim_log = ReadFile(dir / "sim" / "steps.csv"), hosts_log = ReadFile(dir / "out" / "steps.csv");
  const std::size_t header_size = sim_log.find('\n') + 1;
  ASSERT_GT(header_size, 1u) << "caging-sim's log has no header line";
  ASSERT_GE(hosts_log.size(), header_size) << "the recorder's log lacks even the header: " << hosts_log;
  EXPECT_EQ(hosts_log.back(), '\n') << "the recorder's log ends in a torn line";
  EXPECT_EQ(sim_log.substr(0, hosts_log.size()), hosts_log) << "the recorder's log is not caging-sim's as far as it goes";
  if (code == 0) {
    EXPECT_EQ(sim_log, hosts_log);
  } else {
    EXPECT_LT(hosts_log.size(), sim_log.size()) << "the recorder said it lost a sample but logged every period";
  }
  EXPECT_TRUE(ProcessesOnDomain(domain).empty());
}

}  // namespace
}  // namespace caging::testing
