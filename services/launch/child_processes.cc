#include "child_processes.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <stdexcept>
#include <thread>

#include "bus.h"
#include "wire.h"

namespace caging::launch {

namespace {

constexpr double kHeldCpuWaitShare = 0.35;
constexpr std::chrono::milliseconds kCpuProbeWindow{100};

}  // namespace

std::string CpuList(const std::vector<int>& cpus) {
  std::string list;
  for (int cpu : cpus) list += (list.empty() ? "" : ",") + std::to_string(cpu);
  return list;
}

std::vector<int> PinnableCpus(const std::vector<int>& allowed, bool say_what_is_left_out) {
  const std::map<int, double> shares = wire::BatchWaitShares(allowed, kCpuProbeWindow);
  std::vector<int> free;
  std::string held;
  for (int cpu : allowed) {
    const auto share = shares.find(cpu);
    if (share == shares.end() || share->second < kHeldCpuWaitShare) {
      free.push_back(cpu);
      continue;
    }
    held += (held.empty() ? "" : ", ") + std::string("CPU ") + std::to_string(cpu) + " (a thread woken there for " +
            std::to_string(kCpuProbeWindow.count()) + " ms waited " + std::to_string(std::lround(100 * share->second)) +
            " % of the time)";
  }
  if (!held.empty() && say_what_is_left_out) {
    std::cerr << "caging-launch: other work holds " << held << ": "
              << (free.empty() ? std::string("the processes are not pinned")
                               : "the processes are pinned to CPU " + CpuList(free) + " only")
              << " (--pin-cpus on pins them over every CPU all the same)\n";
  }
  return free;
}

Child Spawn(const std::string& name, const std::string& binary, const std::vector<std::string>& args,
            const std::string& log_path) {
  Child child;
  child.name = name;
  child.binary = binary;
  child.args = args;
  child.log_path = log_path;
  // Everything the child needs is made before the fork: between fork and exec only async-signal-safe calls.
  const pid_t launcher = getpid();
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(binary.c_str()));
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const std::string launcher_name = std::string(wire::kLauncherPidVariable) + "=";
  const std::string launcher_entry = launcher_name + std::to_string(launcher);
  std::vector<char*> envp;  // this environment, less any launcher's pid of its own (a launcher started by one)
  for (char** e = environ; *e != nullptr; ++e) {
    if (std::strncmp(*e, launcher_name.c_str(), launcher_name.size()) != 0) envp.push_back(*e);
  }
  envp.push_back(const_cast<char*>(launcher_entry.c_str()));
  envp.push_back(nullptr);
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("fork failed for " + name);
  if (pid == 0) {
    // However the launcher ends, SIGKILL included, the kernel asks the child to stop as SIGINT or SIGTERM does;
    // a launcher that died before this line is caught by the parent's pid.
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != launcher) _exit(126);
    const int fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd >= 0) {
      dup2(fd, STDOUT_FILENO);
      dup2(fd, STDERR_FILENO);
      close(fd);
    }
    execve(binary.c_str(), argv.data(), envp.data());
    static const char failed[] = "exec failed\n";
    (void)!write(STDERR_FILENO, failed, sizeof failed - 1);
    _exit(127);
  }
  child.pid = pid;
  return child;
}

Child* Reap(std::vector<Child>& children) {
  Child* failed = nullptr;
  for (Child& c : children) {
    if (c.exited || c.restart_at) continue;
    int status = 0;
    while (waitpid(c.pid, &status, WNOHANG | WUNTRACED | WCONTINUED) == c.pid) {
      if (WIFSTOPPED(status) || WIFCONTINUED(status)) {
        c.stopped = WIFSTOPPED(status);
        c.stop_changed = true;
        continue;
      }
      c.exited = true;
      c.status = status;
      if (!(WIFEXITED(status) && WEXITSTATUS(status) == 0) && !failed) failed = &c;
      break;
    }
  }
  return failed;
}

void StopAll(std::vector<Child>& children, std::chrono::milliseconds grace) {
  bool killed = false;
  for (Child& c : children) {
    if (!c.exited) kill(c.pid, SIGCONT);  // a frozen one must run to stop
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
    c.killed_once = c.killed_once || WIFSIGNALED(c.status);
  }
  if (killed) caging::dds::RemoveSharedMemoryDebris();
}

std::string Describe(const Child& c) {
  if (WIFEXITED(c.status)) return c.name + " exited with code " + std::to_string(WEXITSTATUS(c.status));
  if (WIFSIGNALED(c.status)) return c.name + " was killed by signal " + std::to_string(WTERMSIG(c.status));
  return c.name + " ended";
}

}  // namespace caging::launch
