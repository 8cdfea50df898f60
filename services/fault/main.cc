// caging-fault: injects a fault into a running distributed mission, as caging-launch --fault does.
//
//   caging-fault --fault SPEC --config FILE [--domain D] [--transport shm|udp] [--discovery-server IP:PORT]
//                [--profiles FILE]
//
// SPEC is KIND:PARTICIPANT[@T][+DURATION][=VALUE] (services/dds/faults.h). With @T it waits until the mission's
// clock (the coordinator's status) reaches T; else it acts at once. Kill and freeze signal the participant's
// process, found from its announcement: it must run on this host. Delay and spin are sent to the participant's
// fault hook, drop and stale to the coordinators'. A freeze keeps this tool running until the participant is
// continued.
// Exit code: 0 done, 2 bad input, 3 the participant was not found or the mission ended first.
#include <signal.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iostream>

#include "faults.h"
#include "wire.h"

namespace {

using namespace caging;

constexpr auto kFindTimeout = std::chrono::seconds(10);

// The pid of the participant's process on this host (its announcement names it), or -1.
int FindProcess(caging::dds::Bus& bus, caging::dds::Reader<msg::AnnouncePubSubType>& announcements, const std::string& name) {
  int pid = -1;
  bus.WaitUntil(
      [&] {
        for (auto& q = announcements.queue(); !q.empty(); q.pop_front()) {
          if (q.front().participant().to_string() == name) pid = q.front().pid();
        }
        return pid > 0 || wire::StopRequested();
      },
      kFindTimeout);
  if (pid <= 0) return -1;
  std::ifstream cmdline("/proc/" + std::to_string(pid) + "/cmdline");
  std::string program;
  std::getline(cmdline, program, '\0');
  return program.find("caging-") != std::string::npos ? pid : -1;  // another host's pid, or a reused one
}

// Waits until the mission's clock reaches t; false if it ended first, or went silent (the mission may start later:
// the first status is waited for as long as the services wait for each other).
bool AwaitMissionTime(caging::dds::Bus& bus, caging::dds::Reader<msg::StepStatusPubSubType>& status, double dt_s, double t) {
  bool reached = false, ended = false, started = false;
  for (;;) {
    const bool heard = bus.WaitUntil(
        [&] {
          for (auto& q = status.queue(); !q.empty(); q.pop_front(), started = true) {
            if (q.front().finished()) ended = true;
            if (static_cast<double>(q.front().tick()) * dt_s >= t) reached = true;
          }
          return reached || ended || wire::StopRequested();
        },
        started ? std::chrono::seconds(5) : std::chrono::duration_cast<std::chrono::seconds>(wire::kStartTimeout));
    if (reached) return true;
    if (ended || !heard || wire::StopRequested()) return false;
  }
}

}  // namespace

int main(int argc, char** argv) {
  wire::InstallStopSignals();
  caging::dds::BusOptions bus_options;
  wire::FaultSpec fault;
  Scene scene;
  try {
    std::vector<Flag> declared = wire::BusFlags();
    declared.push_back({"--config", "FILE", "the mission's scene (which robots there are)"});
    declared.push_back({"--fault", "SPEC", "the fault, at mission time T or now: KIND:PARTICIPANT[@T][+D][=V] "
                                           "(docs/faults.md)"});
    const CommandLine flags("caging-fault", "Injects a fault into a running mission.", argc, argv, declared);
    if (flags.help_asked()) {
      std::cout << flags.help();
      return 0;
    }
    bus_options = wire::ReadBusOptions(flags);
    scene = wire::LoadServiceScene(flags.Required("--config"));
    fault = wire::ParseFaultSpec(flags.Required("--fault"), scene.robots(), true);
  } catch (const std::exception& e) {
    std::cerr << "caging-fault: " << e.what() << "\n";
    return 2;
  }
  try {
    caging::dds::Bus bus("fault-injector", bus_options);
    caging::dds::Reader<msg::AnnouncePubSubType> announcements(bus, wire::kAnnounceTopic, "announce");
    caging::dds::Reader<msg::StepStatusPubSubType> status(bus, wire::kStatusTopic, "watch");
    caging::dds::Writer<msg::FaultCommandPubSubType> commands(bus, wire::kFaultTopic, "control");
    if (fault.at_s && !AwaitMissionTime(bus, status, scene.dt_s, *fault.at_s)) {
      std::cerr << "caging-fault: the mission did not reach t = " << *fault.at_s << " s\n";
      return 3;
    }
    if (wire::IsSignalFault(fault)) {
      const int pid = FindProcess(bus, announcements, fault.participant);
      if (pid < 0) {
        std::cerr << "caging-fault: no process of " << fault.participant << " on this host\n";
        return 3;
      }
      const bool freeze = fault.kind == caging::ParticipantFault::kFreeze;
      kill(pid, freeze ? SIGSTOP : SIGKILL);
      std::cerr << "caging-fault: " << caging::ParticipantFaultName(fault.kind) << " " << fault.participant << " (pid "
                << pid << ")\n";
      if (freeze) {
        std::this_thread::sleep_for(std::chrono::nanoseconds(static_cast<long long>(fault.duration_s * 1e9)));
        kill(pid, SIGCONT);
        std::cerr << "caging-fault: continued " << fault.participant << "\n";
      }
      return 0;
    }
    const auto wait_start = std::chrono::steady_clock::now();
    while (commands.matched() == 0 && std::chrono::steady_clock::now() - wait_start < kFindTimeout) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (commands.matched() == 0) {
      std::cerr << "caging-fault: no participant reads fault commands on domain " << bus_options.domain << "\n";
      return 3;
    }
    for (const std::string& to : wire::CommandAddressees(fault)) {
      msg::FaultCommand command = wire::ToCommand(fault, to, 1);
      commands.Write(command);
    }
    commands.AwaitAcknowledged();
    std::cerr << "caging-fault: sent " << fault.text << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "caging-fault: " << e.what() << "\n";
    return 3;
  }
}
