// caging-launch: the distributed mission on this host. It starts the coordinator, the environment and one robot
// process per robot of the scene, records the mission from the wire (a recorder participant of its own), shows
// progress, and writes the same summary.json and steps.csv as caging-sim, plus every process's figures.
//
//   caging-launch --config FILE --out DIR [--mode lockstep|realtime] [--agent dtmc|fsm] [--seed N] [--domain D]
//                 [--transport shm|udp] [--discovery-server IP:PORT] [--profiles FILE] [--quiet] [--record-only]
//
// --record-only starts no process: it records a mission whose processes were started by hand (across hosts).
// --agent and --seed then only label the summary: they must match the coordinator's.
//
// Ctrl-C, or any process dying, stops every process. Exit code: 0 the mission succeeded, 1 it failed, 2 bad input
// (nothing written), 3 a process failed or the run was interrupted.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>

#include "caging/mission_recorder.h"
#include "caging/run_output.h"
#include "wire.h"

namespace {

using namespace caging;


constexpr const char* kUsage =
    "usage: caging-launch --config FILE --out DIR [--mode lockstep|realtime] [--agent dtmc|fsm] [--seed N]\n"
    "                     [--domain D]\n"
    "                     [--transport shm|udp] [--discovery-server IP:PORT] [--profiles FILE] [--quiet]\n"
    "                     [--record-only]\n";

struct Child {
  std::string name;
  pid_t pid = -1;
  int status = 0;
  bool exited = false;
};

// Starts binary with args, its output into log_path.
Child Spawn(const std::string& name, const std::string& binary, const std::vector<std::string>& args,
            const std::string& log_path) {
  Child child{name};
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("fork failed for " + name);
  if (pid == 0) {
    const int fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      dup2(fd, STDOUT_FILENO);
      dup2(fd, STDERR_FILENO);
      close(fd);
    }
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(binary.c_str()));
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(binary.c_str(), argv.data());
    std::perror(("exec " + binary).c_str());
    _exit(127);
  }
  child.pid = pid;
  return child;
}

// Reaps children that exited; returns the first one that failed (non-zero or by a signal), or null.
const Child* Reap(std::vector<Child>& children) {
  const Child* failed = nullptr;
  for (Child& c : children) {
    if (c.exited) continue;
    int status = 0;
    if (waitpid(c.pid, &status, WNOHANG) == c.pid) {
      c.exited = true;
      c.status = status;
      if (!(WIFEXITED(status) && WEXITSTATUS(status) == 0) && !failed) failed = &c;
    }
  }
  return failed;
}

// A killed participant leaves its shared-memory files in /dev/shm (Fast DDS 2.9's `fastdds shm clean` does not
// recognise them as zombies). A Fast DDS file no live process maps is debris: it is removed with its lock file and
// semaphore. Files other participants still use, of this mission or any other, are mapped and stay.
void RemoveSharedMemoryDebris() {
  namespace fs = std::filesystem;
  std::set<std::string> mapped;
  std::error_code error;
  for (const auto& proc : fs::directory_iterator("/proc", error)) {
    std::ifstream maps(proc.path() / "maps");
    std::string line;
    while (std::getline(maps, line)) {
      const size_t at = line.find("/dev/shm/");
      if (at != std::string::npos) mapped.insert(line.substr(at + 9));
    }
  }
  for (const auto& entry : fs::directory_iterator("/dev/shm", error)) {
    const std::string name = entry.path().filename();
    if (name.rfind("fastrtps_", 0) != 0 || (name.size() > 3 && name.substr(name.size() - 3) == "_el")) continue;
    if (mapped.count(name)) continue;
    fs::remove(entry.path(), error);
    fs::remove(fs::path("/dev/shm") / (name + "_el"), error);
    fs::remove(fs::path("/dev/shm") / ("sem." + name + "_mutex"), error);
  }
}

// Asks every process still running to stop, and makes sure it does, cleaning after any it had to kill.
void StopAll(std::vector<Child>& children, std::chrono::milliseconds grace) {
  bool killed = false;
  for (Child& c : children) {
    if (!c.exited) kill(c.pid, SIGTERM);
  }
  const auto deadline = std::chrono::steady_clock::now() + grace;
  for (Child& c : children) {
    while (!c.exited) {
      int status = 0;
      if (waitpid(c.pid, &status, WNOHANG) == c.pid) {
        c.exited = true;
        c.status = status;
      } else if (std::chrono::steady_clock::now() > deadline) {
        kill(c.pid, SIGKILL);
        waitpid(c.pid, &status, 0);
        c.exited = true;
        c.status = status;
        killed = true;
      } else {
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
    }
    if (WIFSIGNALED(c.status) && WTERMSIG(c.status) == SIGKILL) killed = true;
  }
  if (killed) RemoveSharedMemoryDebris();
}

std::string Describe(const Child& c) {
  if (WIFEXITED(c.status)) return c.name + " exited with code " + std::to_string(WEXITSTATUS(c.status));
  if (WIFSIGNALED(c.status)) return c.name + " was killed by signal " + std::to_string(WTERMSIG(c.status));
  return c.name + " ended";
}

// Everything crossing the wire for one tick, as the recorder collects it.
struct Tick {
  std::map<int, msg::RobotState> states;
  std::map<int, msg::RobotEnvironment> environment;
  std::optional<msg::ObjectState> object;
  std::optional<msg::StepStatus> status;
};

}  // namespace

int main(int argc, char** argv) {
  wire::InstallStopSignals();
  wire::ServiceOptions options;
  Scene scene;
  std::string out_dir, agent_name, mode_name;
  wire::Mode mode = wire::Mode::kLockstep;
  std::uint64_t seed = 0;
  bool quiet = false;
  bool record_only = false;  // the processes run elsewhere (other hosts): only record
  std::vector<std::string> common_args;
  try {
    std::vector<std::string> value_flags = wire::ServiceValueFlags();
    for (const char* f : {"--out", "--mode", "--agent", "--seed"}) value_flags.push_back(f);
    const CommandLine flags(argc, argv, value_flags, {"--quiet", "--help", "--record-only"});
    if (flags.has("--help")) {
      std::cout << kUsage;
      return 0;
    }
    options = wire::ReadServiceOptions(flags);
    out_dir = flags.Required("--out");
    mode_name = flags.Get("--mode", "lockstep");
    mode = wire::ParseMode(mode_name);
    agent_name = flags.Get("--agent", "dtmc");
    if (agent_name != "dtmc" && agent_name != "fsm") {
      throw UsageError("--agent must be 'dtmc' or 'fsm', got '" + agent_name + "'");
    }
    scene = wire::LoadServiceScene(options.config);
    seed = flags.GetUint("--seed", scene.agent.default_seed);
    quiet = flags.has("--quiet");
    record_only = flags.has("--record-only");
    std::error_code error;
    std::filesystem::create_directories(std::filesystem::path(out_dir) / "logs", error);
    if (error) throw UsageError("--out " + out_dir + ": cannot create the directory: " + error.message());
    common_args = {"--mode", mode_name, "--config", std::filesystem::absolute(options.config).string(), "--domain",
                   std::to_string(options.bus.domain), "--transport", options.bus.transport, "--profiles",
                   options.bus.profiles_file};
    if (!options.bus.discovery_server.empty()) {
      common_args.insert(common_args.end(), {"--discovery-server", options.bus.discovery_server});
    }
  } catch (const UsageError& e) {
    std::cerr << "caging-launch: " << e.what() << "\n" << kUsage;
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "caging-launch: " << e.what() << "\n";
    return 2;
  }

  const int n = scene.robots();
  const AgentKind agent = agent_name == "dtmc" ? AgentKind::kDtmc : AgentKind::kFsm;
  const std::filesystem::path out(out_dir);
  std::vector<Child> children;
  int exit_code = 0;
  try {
    caging::dds::Bus bus("recorder", options.bus);
    caging::dds::Writer<msg::AnnouncePubSubType> announce(bus, wire::kAnnounceTopic, "announce");
    caging::dds::Reader<msg::RobotStatePubSubType> states(bus, wire::kRobotStateTopic, "control");
    caging::dds::Reader<msg::RobotEnvironmentPubSubType> environment(bus, wire::kEnvironmentTopic, "control");
    caging::dds::Reader<msg::ObjectStatePubSubType> objects(bus, wire::kObjectTopic, "control");
    caging::dds::Reader<msg::StepStatusPubSubType> status(bus, wire::kStatusTopic, "control");
    wire::Announce(announce, "recorder", "recorder", -1, scene.digest);

    const std::filesystem::path bin = std::filesystem::read_symlink("/proc/self/exe").parent_path();
    auto spawn = [&](const std::string& name, const std::string& binary, std::vector<std::string> args) {
      args.insert(args.end(), common_args.begin(), common_args.end());
      args.insert(args.end(), {"--stats", (out / "logs" / (name + ".json")).string()});
      children.push_back(Spawn(name, (bin / binary).string(), args, (out / "logs" / (name + ".log")).string()));
    };
    if (!record_only) {
      spawn("coordinator", "caging-coordinator", {"--agent", agent_name, "--seed", std::to_string(seed)});
      spawn("environment", "caging-environment", {});
      for (int i = 0; i < n; ++i) spawn("robot-" + std::to_string(i), "caging-robot", {"--id", std::to_string(i)});
    }

    MissionRecorder recorder(scene);
    StepLogWriter log(out_dir, n);
    std::map<std::uint64_t, Tick> ticks;
    std::uint64_t next = 0;  // the next tick whose record is written
    std::optional<msg::StepStatus> finished;
    TeamState team(n), next_team(n);
    ProximityTable proximity;
    proximity.Resize(n, static_cast<int>(scene.obstacles.size()));
    Eigen::VectorXd contact = Eigen::VectorXd::Zero(3 * n);
    StepRecord record;
    const auto start = std::chrono::steady_clock::now();
    const RobotinoModel model(scene.robot);
    const std::uint64_t progress_every = std::max<std::uint64_t>(1, std::llround(1.0 / scene.dt_s));

    auto complete_state = [&](const Tick& t) {
      return static_cast<int>(t.states.size()) == n && static_cast<int>(t.environment.size()) == n && t.object;
    };
    auto team_of = [&](const Tick& t, TeamState* into) {
      for (const auto& [i, s] : t.states) wire::FromMessage(s, into);
    };
    auto observe_state = [&](const Tick& t, PhaseId phase) {
      team_of(t, &team);
      for (const auto& [i, e] : t.environment) wire::FromMessage(e, &proximity, &contact);
      recorder.ObserveState(team, wire::FromMessage(*t.object), proximity, phase);
    };

    // The record of one period: the coordinator's account of it, the states at its start (`now`) and the torques
    // the robots applied over it (reported with the states of `after`).
    auto write_record = [&](const msg::StepStatus& status_message, const Tick& now, const Tick& after) {
      wire::FromStatus(status_message, &record);
      record.time_s = static_cast<double>(status_message.tick()) * scene.dt_s;
      team_of(now, &team);
      const ObjectState object = wire::FromMessage(*now.object);
      FillStateRecord(team, object, &record);
      for (const auto& [i, s] : after.states) {
        for (int k = 0; k < 3; ++k) record.wheel_torques(3 * i + k) = s.applied_wheel_torques()[k];
      }
      recorder.ObservePeriod(team, object, record.phase);
      CheckRecordFinite(record);
      log.Append(record);
      if (!quiet && status_message.tick() % progress_every == 0) {
        std::fputs(ProgressLine(record, scene.object_goal).c_str(), stderr);
      }
      observe_state(after, record.phase);
    };
    Tick latest;                               // realtime: the newest of everything
    std::vector<msg::StepStatus> statuses;     // realtime: reported, not yet recorded

    bool observed_initial = false;
    std::string failure;
    while (!wire::StopRequested()) {
      bus.WaitUntil(
          [&] {
            bool any = false;
            for (auto& q = states.queue(); !q.empty(); q.pop_front(), any = true) {
              ticks[q.front().tick()].states[q.front().robot_id()] = q.front();
            }
            for (auto& q = environment.queue(); !q.empty(); q.pop_front(), any = true) {
              ticks[q.front().tick()].environment[q.front().robot_id()] = q.front();
            }
            for (auto& q = objects.queue(); !q.empty(); q.pop_front(), any = true) ticks[q.front().tick()].object = q.front();
            for (auto& q = status.queue(); !q.empty(); q.pop_front(), any = true) {
              if (q.front().finished()) {
                finished = q.front();
              } else {
                ticks[q.front().tick()].status = q.front();
              }
            }
            return any || wire::StopRequested();  // sleep while nothing arrives
          },
          std::chrono::milliseconds(50));
      if (mode == wire::Mode::kLockstep) {
        if (!observed_initial && ticks.count(0) && complete_state(ticks[0])) {
          observe_state(ticks[0], PhaseId::kFormation);
          observed_initial = true;
        }
        // Record k needs its status and the states of k + 1 (the torques the robots applied over k).
        while (observed_initial && ticks.count(next) && ticks[next].status && ticks.count(next + 1) &&
               complete_state(ticks[next + 1])) {
          Tick& now = ticks[next];
          Tick& after = ticks[next + 1];
          write_record(*now.status, now, after);
          ticks.erase(next);
          ++next;
        }
      } else {
        // Realtime: the processes' ticks are their own; a period is recorded when the coordinator reports it,
        // with the newest states and measurements seen then.
        for (auto& [t, data] : ticks) {
          for (auto& [i, s] : data.states) latest.states[i] = s;
          for (auto& [i, e] : data.environment) latest.environment[i] = e;
          if (data.object) latest.object = data.object;
          if (data.status) statuses.push_back(*data.status);
        }
        ticks.clear();
        if (!observed_initial && complete_state(latest)) {
          observe_state(latest, PhaseId::kFormation);
          observed_initial = true;
        }
        std::sort(statuses.begin(), statuses.end(), [](const auto& a, const auto& b) { return a.tick() < b.tick(); });
        while (observed_initial && !statuses.empty()) {
          write_record(statuses.front(), latest, latest);
          statuses.erase(statuses.begin());
          ++next;
        }
      }
      if (finished && next >= finished->tick()) break;
      if (const Child* dead = Reap(children)) {
        failure = Describe(*dead) + " before the mission ended (see " + (out / "logs" / (dead->name + ".log")).string() + ")";
        break;
      }
    }
    if (wire::StopRequested() && failure.empty()) failure = "interrupted";
    log.Close();
    StopAll(children, failure.empty() ? std::chrono::milliseconds(5000) : std::chrono::milliseconds(3000));
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    MissionSummary summary;
    if (finished) {
      const Tick& last = mode == wire::Mode::kLockstep ? ticks[finished->tick()] : latest;
      TeamState final_team(n);
      team_of(last, &final_team);
      summary = recorder.Summarize(wire::OutcomeFromStatus(*finished, agent, seed, scene.dt_s), final_team,
                                   last.object ? wire::FromMessage(*last.object) : ObjectState{}, wall);
    } else {
      MissionOutcome outcome;
      outcome.agent = agent;
      outcome.seed = seed;
      outcome.steps = static_cast<long>(next);
      outcome.time_s = next * scene.dt_s;
      outcome.parking_slots.resize(n);
      for (int i = 0; i < n; ++i) outcome.parking_slots[i] = i;
      summary = recorder.Summarize(outcome, team, ObjectState{}, wall);
    }
    if (!failure.empty()) {
      summary.success = false;
      summary.failures.insert(summary.failures.begin(), failure);
      exit_code = 3;
    }
    for (const Child& c : children) {
      if (!(WIFEXITED(c.status) && WEXITSTATUS(c.status) == 0) && exit_code == 0) {
        summary.success = false;
        summary.failures.push_back(Describe(c));
        exit_code = 3;
      }
    }
    WriteSummary(out_dir, summary);
    if (!quiet) {
      std::fprintf(stderr, "%s: %s in %.2f s simulated (%ld steps, %.3f s wall, %.0f ticks/s); object %.3f m from goal\n",
                   scene.name.c_str(), summary.success ? "SUCCESS" : "FAILURE", summary.sim_time_s, summary.steps,
                   wall, summary.steps / std::max(wall, 1e-9), summary.final_object_error_m);
      for (const std::string& f : summary.failures) std::fprintf(stderr, "  failure: %s\n", f.c_str());
    }
    if (exit_code == 0) exit_code = summary.success ? 0 : 1;
  } catch (const std::exception& e) {
    std::cerr << "caging-launch: " << e.what() << "\n";
    StopAll(children, std::chrono::milliseconds(3000));
    return 3;
  }
  return exit_code;
}
