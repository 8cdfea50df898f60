#include "bus.h"

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <fastrtps/utils/IPLocator.h>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/file.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <iostream>
#include <optional>
#include <utility>

namespace caging::dds {

namespace fdds = eprosima::fastdds::dds;

std::string DefaultProfilesFile() {
  std::error_code error;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", error);
  if (!error) {
    for (const auto& candidate : {exe.parent_path() / "../../deploy/qos/caging_profiles.xml",
                                  exe.parent_path() / "../share/caging/caging_profiles.xml"}) {
      if (std::filesystem::exists(candidate)) return std::filesystem::weakly_canonical(candidate).string();
    }
  }
  return "deploy/qos/caging_profiles.xml";
}

namespace {

// As many participants per domain and host as unicast discovery reaches (maxInitialPeersRange in the profile file).
constexpr int kParticipantIdsPerHost = 64;

// The unicast ports of participant `id` in `domain` (Fast DDS's defaults: metatraffic, then user traffic; shared
// memory names its ports with the same numbers).
int MetatrafficPort(int domain, int id) { return 7400 + 250 * domain + 10 + 2 * id; }

bool UdpPortFree(int port) {
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) return true;  // cannot tell: let Fast DDS try
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_ANY);
  address.sin_port = htons(static_cast<uint16_t>(port));
  const bool free = bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0;
  close(fd);
  return free;
}

// The lowest participant id of the domain whose ports are free and have no shared-memory files on this host, or -1.
// Fast DDS would take the lowest free id, which after a kill -9 is the dead participant's: its port files stay
// behind, mapped by the processes that sent to it, and a participant that opens them again gets nothing for about
// a second (measured: a killed robot's restart took 1.3 s to rejoin instead of 0.26 s).
int UnusedParticipantId(int domain) {
  std::error_code error;
  for (int id = 0; id < kParticipantIdsPerHost; ++id) {
    const int port = MetatrafficPort(domain, id);
    bool files = false;
    for (int p : {port, port + 1}) files = files || std::filesystem::exists("/dev/shm/fastrtps_port" + std::to_string(p), error);
    if (!files && UdpPortFree(port) && UdpPortFree(port + 1)) return id;
  }
  return -1;
}

}  // namespace

SharedMemoryLock::SharedMemoryLock() : fd_(open("/dev/shm", O_RDONLY | O_DIRECTORY)) {
  if (fd_ < 0) return;
  while (flock(fd_, LOCK_EX) != 0 && errno == EINTR) {
  }
}

SharedMemoryLock::~SharedMemoryLock() {
  if (fd_ >= 0) close(fd_);  // releases the lock
}

void RemoveSharedMemoryDebris() {
  namespace fs = std::filesystem;
  const SharedMemoryLock lock;  // no participant is between making its files and mapping them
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


Bus::Bus(const std::string& name, const BusOptions& options, fdds::DomainParticipantListener* listener) {
  if (options.transport != "shm" && options.transport != "udp") {
    throw DdsError("transport must be 'shm' or 'udp', got '" + options.transport + "'");
  }
  if (options.domain < 0 || options.domain > 232) {
    throw DdsError("domain id must lie in [0, 232], got " + std::to_string(options.domain));
  }
  // Only our profile file: a stray DEFAULT_FASTRTPS_PROFILES.xml in the working directory must not change the QoS.
  setenv("SKIP_DEFAULT_XML_FILE", "1", 1);
  auto* factory = fdds::DomainParticipantFactory::get_instance();
  if (factory->load_XML_profiles_file(options.profiles_file) != ReturnCode_t::RETCODE_OK) {
    throw DdsError(options.profiles_file + ": cannot load the QoS profiles");
  }
  fdds::DomainParticipantQos qos;
  if (factory->get_participant_qos_from_profile("caging_" + options.transport, qos) != ReturnCode_t::RETCODE_OK) {
    throw DdsError(options.profiles_file + ": no participant profile 'caging_" + options.transport + "'");
  }
  qos.name(name);
  if (!options.discovery_server.empty()) {
    const size_t colon = options.discovery_server.rfind(':');
    if (colon == std::string::npos) throw DdsError("discovery server must be ip:port, got '" + options.discovery_server + "'");
    eprosima::fastrtps::rtps::RemoteServerAttributes server;
    server.ReadguidPrefix("44.53.00.5f.45.50.52.4f.53.49.4d.41");  // the default server id 0
    eprosima::fastrtps::rtps::Locator_t locator;
    eprosima::fastrtps::rtps::IPLocator::setIPv4(locator, options.discovery_server.substr(0, colon));
    locator.port = static_cast<uint32_t>(std::stoul(options.discovery_server.substr(colon + 1)));
    server.metatrafficUnicastLocatorList.push_back(locator);
    qos.wire_protocol().builtin.discovery_config.discoveryProtocol = eprosima::fastrtps::rtps::DiscoveryProtocol_t::CLIENT;
    qos.wire_protocol().builtin.discovery_config.m_DiscoveryServers.push_back(server);
  }
  std::optional<SharedMemoryLock> id_lock;
  if (options.transport == "shm") {
    id_lock.emplace();
    const int id = UnusedParticipantId(options.domain);
    if (id >= 0) {
      qos.wire_protocol().participant_id = id;
    } else {
      std::cerr << name << ": every participant id below " << kParticipantIdsPerHost << " of domain " << options.domain
                << " is taken or left ports in /dev/shm; Fast DDS picks one (a killed participant's ports are slow to"
                << " reuse, and unicast discovery may not reach it)\n";
    }
  }
  participant_ = factory->create_participant(static_cast<fdds::DomainId_t>(options.domain), qos, listener,
                                             fdds::StatusMask::none());
  id_lock.reset();
  if (!participant_) throw DdsError("cannot create the DDS participant '" + name + "' on domain " + std::to_string(options.domain));
  publisher_ = participant_->create_publisher(participant_->get_default_publisher_qos());
  subscriber_ = participant_->create_subscriber(participant_->get_default_subscriber_qos());
  if (!publisher_ || !subscriber_) {
    participant_->delete_contained_entities();
    factory->delete_participant(participant_);
    throw DdsError("cannot create the publisher and subscriber of '" + name + "'");
  }
}

Bus::~Bus() {
  // Endpoints are deleted by their owners (Writer, Reader) first; then what is left, in reverse order.
  participant_->delete_publisher(publisher_);
  participant_->delete_subscriber(subscriber_);
  for (auto& [name, topic] : topics_) participant_->delete_topic(topic);
  fdds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
}

fdds::Topic* Bus::TopicFor(const std::string& name, fdds::TopicDataType* type) {
  fdds::TypeSupport support(type);  // owns the type
  const std::string type_name = support.get_type_name();
  if (!types_.count(type_name)) {
    if (support.register_type(participant_) != ReturnCode_t::RETCODE_OK) throw DdsError("cannot register type " + type_name);
    types_.emplace(type_name, support);
  }
  auto it = topics_.find(name);
  if (it != topics_.end()) return it->second;
  fdds::Topic* topic = participant_->create_topic(name, type_name, fdds::TOPIC_QOS_DEFAULT);
  if (!topic) throw DdsError("cannot create topic '" + name + "'");
  topics_.emplace(name, topic);
  return topic;
}

void DelayLine::SetDelay(std::chrono::nanoseconds delay) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (stopping_) return;
  delay_ = delay;
  if (delay.count() > 0) active_.store(true, std::memory_order_release);
  if (delay.count() > 0 && !thread_.joinable()) thread_ = std::thread([this] { Run(); });
  changed_.notify_all();
}

void DelayLine::Defer(std::function<void()> write) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (stopping_) return;
  held_.emplace_back(std::chrono::steady_clock::now() + delay_, std::move(write));
  changed_.notify_all();
}

void DelayLine::Run() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stopping_) {
    if (held_.empty()) {
      if (delay_.count() == 0) active_.store(false, std::memory_order_release);  // caught up: writes go direct
      changed_.wait(lock);
      continue;
    }
    const auto due = held_.front().first;
    if (std::chrono::steady_clock::now() < due) {
      changed_.wait_until(lock, due);
      continue;
    }
    std::function<void()> write = std::move(held_.front().second);
    held_.pop_front();
    lock.unlock();
    write();
    lock.lock();
  }
}

void DelayLine::Stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
    held_.clear();
    active_.store(false, std::memory_order_release);
    changed_.notify_all();
  }
  if (thread_.joinable()) thread_.join();
}

void Bus::Wake() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!waiting_) return;
    woken_ = true;
  }
  // Woken with the lock held, the loop (pinned to this core in lockstep) would run at once, find the lock taken,
  // and sleep again until this thread let go: two more switches a delivery.
  arrived_.notify_one();
}

bool Bus::WaitUntil(const std::function<bool()>& pred, std::chrono::steady_clock::duration timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  std::unique_lock<std::mutex> lock(mutex_);
  struct Waiting {  // however this returns (pred() may throw)
    Bus* bus;
    ~Waiting() { bus->waiting_ = false; }
  } waiting{this};
  waiting_ = true;
  for (;;) {
    woken_ = false;
    if (pred()) return true;
    const auto now = std::chrono::steady_clock::now();
    if (now >= deadline) return false;
    // In slices, so that a predicate that also looks at a signal flag or the clock sees it when no sample arrives.
    const auto slice = std::min<std::chrono::steady_clock::duration>(deadline - now, std::chrono::milliseconds(20));
    arrived_.wait_for(lock, slice, [this] { return woken_; });
  }
}

}  // namespace caging::dds
