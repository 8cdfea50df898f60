// What the integration tests share: the binaries and configs, scratch directories, processes started as a user
// starts them, and what a test may leave behind (processes on its domain, shared-memory files).
#pragma once

#include <fcntl.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <fstream>
#include <optional>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "bus.h"
#include "test_files.h"

namespace caging::testing {

namespace fs = std::filesystem;

inline std::string Bin(const std::string& name) { return std::string(CAGING_BIN_DIR) + "/" + name; }

// A participant of the test's own on `domain`, with the project's profiles.
inline dds::BusOptions TestBusOptions(int domain) {
  dds::BusOptions options;
  options.domain = domain;
  options.profiles_file = dds::DefaultProfilesFile();
  return options;
}


// The paper scene with pieces of its text replaced, in order, written into dir.
using SceneEdits = std::vector<std::pair<std::string, std::string>>;  // find, replace
inline fs::path EditedScene(const fs::path& dir, const SceneEdits& edits) {
  std::string text = ReadFile(ConfigPath("paper_scene.textproto"));
  for (const auto& [find, replace] : edits) {
    const size_t at = text.find(find);
    EXPECT_NE(at, std::string::npos) << "the test's anchor text is gone from paper_scene.textproto: " << find;
    if (at != std::string::npos) text.replace(at, find.size(), replace);
  }
  const fs::path path = dir / "scene.textproto";
  std::ofstream(path) << text;
  return path;
}
inline fs::path EditedScene(const fs::path& dir, const std::string& find, const std::string& replace) {
  return EditedScene(dir, SceneEdits{{find, replace}});
}

// The paper scene's robots started on the formation circle around the object (2.6 m from its centre, 120 degrees
// apart), where the scene starts them 6 to 9 m away: the same carrying of the object past the same obstacles, 21 s
// sooner. A realtime mission with the FSM, seed 1: formation to 6.8 s (the grip's arrangement is already there),
// manipulation to 47.1 s, done at 51.9 s, against 26.9 s, 67.3 s and 73.2 s from the scene's own start.
inline const SceneEdits kRobotsStartedAroundTheObject = {
    {"robot_start { x: 1.0 y: 16.5 theta_rad: 0.0 }", "robot_start { x: 9.0 y: 10.1 theta_rad: 0.0 }"},
    {"robot_start { x: 1.5 y: 8.0 theta_rad: 0.0 }", "robot_start { x: 6.748 y: 6.2 theta_rad: 0.0 }"},
    {"robot_start { x: 3.0 y: 1.5 theta_rad: 0.0 }", "robot_start { x: 11.252 y: 6.2 theta_rad: 0.0 }"}};

// The same, and the object's goal, with the parking slots about it, 8 m on from its start, short of the obstacles
// the scene carries it between: a realtime mission with the FSM, seed 1, in manipulation from 6.8 s to 23.5 s and
// done at 28.3 s, some 28 s of wall-clock time where the scene as shipped takes 73 s.
inline const SceneEdits kShortMission = [] {
  SceneEdits edits = kRobotsStartedAroundTheObject;
  edits.push_back({"goal { x: 31.0 y: 6.0 }", "goal { x: 17.0 y: 7.0 }"});
  edits.push_back({"parking { x: 31.0 y: 10.5 theta_rad: 1.5707963267948966 }",
                   "parking { x: 17.0 y: 11.5 theta_rad: 1.5707963267948966 }"});
  edits.push_back({"parking { x: 27.1 y: 3.75 theta_rad: 3.6651914291880923 }",
                   "parking { x: 13.1 y: 4.75 theta_rad: 3.6651914291880923 }"});
  edits.push_back({"parking { x: 34.9 y: 3.75 theta_rad: -0.5235987755982988 }",
                   "parking { x: 20.9 y: 4.75 theta_rad: -0.5235987755982988 }"});
  return edits;
}();

// A process started from the test, with its output in a file.
struct Process {
  pid_t pid = -1;
  fs::path output;
  Process() = default;
  // One owner per process: a copy destroyed would stop the process the other still waits for.
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;
  Process(Process&& other) noexcept
      : pid(std::exchange(other.pid, -1)), output(std::move(other.output)), code_(other.code_) {}
  Process& operator=(Process&&) = delete;
  int Wait() {
    if (pid <= 0) return code_;
    int status = 0;
    waitpid(pid, &status, 0);
    return Reaped(status);
  }
  // Whether it has ended; Wait and WaitFor then give its exit code.
  bool Ended() {
    int status = 0;
    if (pid > 0 && waitpid(pid, &status, WNOHANG) == pid) Reaped(status);
    return pid <= 0;
  }
  // Waits up to `timeout`; kills the process if it is still running then (and fails the test).
  int WaitFor(std::chrono::seconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      if (Ended()) return code_;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    ADD_FAILURE() << "process " << pid << " still running after " << timeout.count() << " s";
    kill(pid, SIGKILL);
    return Wait();
  }
  // A process a test left running (it failed, or returned early) is asked to stop first: one killed outright
  // leaves its shared-memory files behind, and the next test would find them.
  ~Process() {
    if (pid <= 0) return;
    kill(pid, SIGTERM);
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    int status = 0;
    while (waitpid(pid, &status, WNOHANG) != pid) {
      if (std::chrono::steady_clock::now() > end) {
        kill(pid, SIGKILL);
        Wait();
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }

 private:
  int Reaped(int status) {
    pid = -1;
    code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    return code_;
  }
  int code_ = -1;
};

inline Process Start(const std::vector<std::string>& args, const fs::path& output) {
  Process p;
  p.output = output;
  p.pid = fork();
  if (p.pid == 0) {
    const int fd = open(output.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, STDOUT_FILENO);
    dup2(fd, STDERR_FILENO);
    std::vector<char*> argv;
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  return p;
}

// Runs a process given bad input (args, output to `output`) and expects it refused: exit code 2, with `why` in
// what it wrote.
inline void ExpectRefused(const std::vector<std::string>& args, const fs::path& output, const std::string& why) {
  Process p = Start(args, output);
  EXPECT_EQ(p.WaitFor(std::chrono::seconds(10)), 2) << args[0];
  const std::string said = ReadFile(output);
  EXPECT_NE(said.find(why), std::string::npos) << "expected \"" << why << "\" in:\n" << said;
}

// Processes whose command line carries "--domain D": what a test on domain D may leave behind.
inline std::vector<pid_t> ProcessesOnDomain(int domain) {
  std::vector<pid_t> found;
  for (const auto& entry : fs::directory_iterator("/proc")) {
    const std::string name = entry.path().filename();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::string cmdline = ReadFile(entry.path() / "cmdline");
    std::replace(cmdline.begin(), cmdline.end(), '\0', ' ');
    if (cmdline.find("caging-") != std::string::npos &&
        cmdline.find("--domain " + std::to_string(domain) + " ") != std::string::npos) {
      found.push_back(std::stoi(name));
    }
  }
  return found;
}

inline std::set<std::string> SharedMemoryFiles() {
  std::set<std::string> files;
  for (const auto& entry : fs::directory_iterator("/dev/shm")) files.insert(entry.path().filename());
  return files;
}

// The shared-memory files there now that were not there at `before`: what a test left behind. (One that was there
// may be gone: a launcher that had a participant killed removes the files no live process maps, whoever left them.)
inline std::set<std::string> SharedMemoryFilesAddedSince(const std::set<std::string>& before) {
  std::set<std::string> added;
  for (const std::string& f : SharedMemoryFiles()) {
    if (!before.count(f)) added.insert(f);
  }
  return added;
}

// A number in a flat JSON object (a process's figures); NaN when it is not there.
// Whether this host lets a process take the SCHED_RR priority the launcher asks for realtime missions (20): where
// it refuses (no CAP_SYS_NICE, no rtprio limit), the processes run on the normal scheduler and say so.
inline bool HostGrantsRealtimePriority() {
  bool granted = false;
  std::thread probe([&] {
    sched_param param{};
    param.sched_priority = 20;
    granted = pthread_setschedparam(pthread_self(), SCHED_RR, &param) == 0;
  });
  probe.join();
  return granted;
}

inline double Figure(const std::string& json, const std::string& key) {
  std::smatch m;
  if (!std::regex_search(json, m, std::regex("\"" + key + "\": ([-0-9.e+]+)"))) return std::nan("");
  return std::stod(m[1].str());
}

// Two hosts of a LAN on this one machine: two network namespaces joined by a veth pair, each with a network stack
// and an address of its own, so that every sample between processes on the two crosses a link over UDP, as between
// machines (multicast discovery included). Needs root and iproute2; `why_not()` says what was missing. What still
// runs in them is killed, and they are removed, when this goes: own it longer than the processes started on them.
class TwoHosts {
 public:
  explicit TwoHosts(const fs::path& dir) : dir_(dir) {
    const std::string id = std::to_string(getpid());
    for (int h = 0; h < 2; ++h) {
      namespace_[h] = "caging-test-" + id + (h == 0 ? "-a" : "-b");
      link_[h] = "cgt" + id + (h == 0 ? "a" : "b");
    }
    if (!fs::exists(kIp)) {
      why_not_ = std::string(kIp) + " is not there (Debian's iproute2)";
      return;
    }
    RemoveThoseOfTestsThatDied();
    if (Ip({"netns", "add", namespace_[0]}) != 0) {
      why_not_ = "ip netns add " + namespace_[0] + " failed (it needs root): " + ReadFile(dir_ / "ip.out");
      return;
    }
    made_[0] = true;
    made_[1] = Ip({"netns", "add", namespace_[1]}) == 0;
    const bool linked =
        made_[1] && Ip({"link", "add", link_[0], "type", "veth", "peer", "name", link_[1]}) == 0 &&
        Ip({"link", "set", link_[0], "netns", namespace_[0]}) == 0 && Ip({"link", "set", link_[1], "netns", namespace_[1]}) == 0;
    bool up = linked;
    for (int h = 0; h < 2 && up; ++h) {
      up = Ip({"-n", namespace_[h], "addr", "add", Address(h) + "/24", "dev", link_[h]}) == 0 &&
           Ip({"-n", namespace_[h], "link", "set", link_[h], "up"}) == 0 &&
           Ip({"-n", namespace_[h], "link", "set", "lo", "up"}) == 0;
    }
    if (!up) why_not_ = "the link between " + namespace_[0] + " and " + namespace_[1] + " was not made: " + ReadFile(dir_ / "ip.out");
  }
  TwoHosts(const TwoHosts&) = delete;
  TwoHosts& operator=(const TwoHosts&) = delete;
  ~TwoHosts() {
    for (int h = 0; h < 2; ++h) {
      if (!made_[h]) continue;
      // A process left in a namespace keeps it (and its link) alive after `ip netns delete`.
      Ip({"netns", "pids", namespace_[h]});
      std::istringstream pids(ReadFile(dir_ / "ip.out"));
      for (pid_t pid; pids >> pid;) kill(pid, SIGKILL);
      Ip({"netns", "delete", namespace_[h]});
    }
    if (made_[0]) Ip({"link", "delete", link_[0]});  // a link not moved into its namespace yet (fails otherwise)
  }

  const std::string& why_not() const { return why_not_; }
  bool available() const { return why_not_.empty(); }
  static std::string Address(int host) { return "10.77.0." + std::to_string(host + 1); }
  // The command line that runs `args` on `host` (0 or 1). `ip netns exec` becomes the program: signals reach it.
  std::vector<std::string> On(int host, std::vector<std::string> args) const {
    args.insert(args.begin(), {kIp, "netns", "exec", namespace_[host]});
    return args;
  }
  // The link goes down on host 0's side: nothing passes either way until it is up again.
  bool CutLink() { return Ip({"-n", namespace_[0], "link", "set", link_[0], "down"}) == 0; }
  bool RestoreLink() { return Ip({"-n", namespace_[0], "link", "set", link_[0], "up"}) == 0; }

 private:
  static constexpr const char* kIp = "/usr/sbin/ip";
  // A test process that crashed left its namespaces (named by its pid) and their link.
  void RemoveThoseOfTestsThatDied() {
    std::error_code error;
    for (const auto& entry : fs::directory_iterator("/run/netns", error)) {
      const std::string name = entry.path().filename();
      std::smatch m;
      if (!std::regex_match(name, m, std::regex("caging-test-([0-9]+)-[ab]"))) continue;
      if (kill(std::stoi(m[1]), 0) == 0 || errno != ESRCH) continue;
      Ip({"netns", "delete", name});
    }
  }
  int Ip(std::vector<std::string> args) {
    args.insert(args.begin(), kIp);
    Process ip = Start(args, dir_ / "ip.out");
    return ip.WaitFor(std::chrono::seconds(10));
  }
  fs::path dir_;
  std::string namespace_[2], link_[2], why_not_;
  bool made_[2] = {false, false};
};

// A mission started by hand across TwoHosts, as docs/distributed.md says to across a LAN: the coordinator and the
// environment on `leaders_host`, the robots on host 1, the recorder (caging-launch --record-only, into dir/out) on
// `recorder_host`, and with `standbys_host` the standby coordinator and environment there; every process on UDP,
// with the scene of `config` (the default scene unless given). Each service writes its figures to
// dir/out/logs/<name>.json and what it says to dir/<name>.log. `while_running` is given the recorder as soon as
// everything is started. Every service must exit 0; the recorder's exit code is returned.
struct HandStartedFlags {
  std::string config = ConfigPath("paper_scene.textproto");
  std::vector<std::string> every;     // beyond --config, --domain and --transport: e.g. --mode realtime
  std::vector<std::string> agent;     // the coordinators' and the recorder's: --agent, --seed
  std::vector<std::string> services;  // the services' only: e.g. --realtime-priority
  int leaders_host = 0;
  int recorder_host = 0;
  std::optional<int> standbys_host;
};
inline int RunAcrossTwoHosts(const TwoHosts& hosts, int domain, const fs::path& dir, const HandStartedFlags& flags,
                             const std::function<void(Process& recorder)>& while_running = nullptr) {
  const fs::path logs = dir / "out" / "logs";
  fs::create_directories(logs);
  auto command = [&](const std::string& program, const std::vector<std::string>& own, bool agent, bool service) {
    std::vector<std::string> args = {Bin(program), "--config", flags.config, "--domain", std::to_string(domain),
                                     "--transport", "udp"};
    args.insert(args.end(), own.begin(), own.end());
    args.insert(args.end(), flags.every.begin(), flags.every.end());
    if (agent) args.insert(args.end(), flags.agent.begin(), flags.agent.end());
    if (service) args.insert(args.end(), flags.services.begin(), flags.services.end());
    return args;
  };
  std::vector<Process> services;
  auto service = [&](int host, const std::string& program, const std::string& name, std::vector<std::string> own) {
    own.insert(own.end(), {"--stats", (logs / (name + ".json")).string()});
    services.push_back(Start(hosts.On(host, command(program, own, program == "caging-coordinator", true)),
                             dir / (name + ".log")));
  };
  service(flags.leaders_host, "caging-coordinator", "coordinator", {});
  service(flags.leaders_host, "caging-environment", "environment", {});
  if (flags.standbys_host) {
    service(*flags.standbys_host, "caging-coordinator", "coordinator-2", {"--id", "2", "--standby"});
    service(*flags.standbys_host, "caging-environment", "environment-2", {"--replica", "2", "--standby"});
  }
  for (int i = 0; i < 3; ++i) {
    std::vector<std::string> own = {"--id", std::to_string(i)};
    if (flags.standbys_host) own.insert(own.end(), {"--coordinator-id", "1,2"});
    service(1, "caging-robot", "robot-" + std::to_string(i), own);
  }
  Process recorder = Start(hosts.On(flags.recorder_host, command("caging-launch", {"--record-only", "--out",
                                                                                   (dir / "out").string(), "--quiet"},
                                                                   true, false)),
                           dir / "recorder.log");
  if (while_running) while_running(recorder);
  const int code = recorder.WaitFor(std::chrono::seconds(180));
  for (Process& p : services) EXPECT_EQ(p.WaitFor(std::chrono::seconds(30)), 0) << p.output << ": " << ReadFile(p.output);
  return code;
}

}  // namespace caging::testing
