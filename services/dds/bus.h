// A thin RAII layer over Fast DDS 2.9 for the services: one participant per process (a Bus), typed writers, and
// typed readers whose listeners only copy samples, stamped with their arrival time, into a mailbox that the
// process's own loop drains. Nothing of the process runs on Fast DDS's threads: a listener wakes the loop when its
// reader has had the arrivals the loop asked to be woken for (Reader::WakeAfter), and the loop checks its wait
// condition on its own thread.
//
// QoS comes from one profile file (deploy/qos/caging_profiles.xml), never from code: a participant profile per
// transport ("caging_shm", "caging_udp") and the endpoint profiles ("control", "control_realtime", "status",
// "watch", "announce").
#pragma once

#include <fastdds/dds/core/status/StatusMask.hpp>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace caging::dds {

class DdsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct BusOptions {
  int domain = 0;
  std::string profiles_file;         // deploy/qos/caging_profiles.xml
  std::string transport = "shm";     // "shm" or "udp": the participant profile caging_<transport>
  std::string discovery_server;      // "ip:port", empty: simple discovery
};

// Where the profile file is when none is given: next to the executables' tree (build/bin/../../deploy/qos) or
// installed beside them.
std::string DefaultProfilesFile();

// Held while a participant picks its id and opens its shared-memory ports (Bus), and while a process removes the
// files of dead participants: a lock on the /dev/shm directory itself (no file is made), so that processes started
// together do not pick the same id, and no file is taken for debris between its creation and its mapping.
class SharedMemoryLock {
 public:
  SharedMemoryLock();
  ~SharedMemoryLock();
  SharedMemoryLock(const SharedMemoryLock&) = delete;
  SharedMemoryLock& operator=(const SharedMemoryLock&) = delete;

 private:
  int fd_;
};

// A killed participant leaves its shared-memory files in /dev/shm (Fast DDS 2.9's `fastdds shm clean` does not
// recognise them as zombies). A Fast DDS file no live process maps is debris: it is removed with its lock file and
// semaphore. Files other participants still use, of this mission or any other, are mapped and stay.
void RemoveSharedMemoryDebris();

// The fault hook that delays what a participant publishes: while a delay is set, every write is held back by it
// and sent, in order, by a thread of its own. Off (the normal case) it costs one atomic load per write.
class DelayLine {
 public:
  DelayLine() = default;
  ~DelayLine() { Stop(); }
  DelayLine(const DelayLine&) = delete;
  DelayLine& operator=(const DelayLine&) = delete;

  // A delay of zero ends the fault; what is already held back still goes out when due.
  void SetDelay(std::chrono::nanoseconds delay);
  // Whether a write must go through Defer() (a delay is set, or writes are still held back: order is kept).
  bool active() const { return active_.load(std::memory_order_acquire); }
  void Defer(std::function<void()> write);
  // Drops what is held back and ends the thread (before the writers go).
  void Stop();

 private:
  void Run();
  std::atomic<bool> active_{false};
  std::mutex mutex_;
  std::condition_variable changed_;
  std::chrono::nanoseconds delay_{0};
  std::deque<std::pair<std::chrono::steady_clock::time_point, std::function<void()>>> held_;
  std::thread thread_;
  bool stopping_ = false;
};

// One DomainParticipant, with its publisher and its subscriber.
class Bus {
 public:
  // listener, if given, sees the participant's discovery events from its creation on.
  Bus(const std::string& name, const BusOptions& options,
      eprosima::fastdds::dds::DomainParticipantListener* listener = nullptr);
  ~Bus();
  Bus(const Bus&) = delete;
  Bus& operator=(const Bus&) = delete;

  eprosima::fastdds::dds::DomainParticipant* participant() const { return participant_; }
  eprosima::fastdds::dds::Publisher* publisher() const { return publisher_; }
  eprosima::fastdds::dds::Subscriber* subscriber() const { return subscriber_; }
  // The topic of that name, created (and its type registered) on first use.
  eprosima::fastdds::dds::Topic* TopicFor(const std::string& name, eprosima::fastdds::dds::TopicDataType* type);

  // A reader calls it, on Fast DDS's thread, when it has had the arrivals it wakes the loop for.
  void Wake();
  // Waits until pred() holds or the timeout passes. pred() is checked under the bus's lock, on the calling thread:
  // at once, each time a reader wakes it, and every 20 ms (for a predicate that also looks at a flag or the clock).
  bool WaitUntil(const std::function<bool()>& pred, std::chrono::steady_clock::duration timeout);
  std::mutex& mutex() { return mutex_; }
  DelayLine& delay_line() { return delay_line_; }

 private:
  eprosima::fastdds::dds::DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::Publisher* publisher_ = nullptr;
  eprosima::fastdds::dds::Subscriber* subscriber_ = nullptr;
  std::map<std::string, eprosima::fastdds::dds::Topic*> topics_;
  std::map<std::string, eprosima::fastdds::dds::TypeSupport> types_;
  std::mutex mutex_;
  std::condition_variable arrived_;
  bool waiting_ = false;  // a WaitUntil is waiting
  bool woken_ = false;    // a reader woke it since it last checked its condition
  DelayLine delay_line_;
};

// How a process's loop waits for its node's inputs. `take()` runs under the bus's lock, on this thread: it moves
// what the readers hold into the process's inbox and says whether the loop is to look (something came that the node
// needs); `deliver()` then hands the inbox to the node outside the lock (a node may send as it takes a sample in,
// and a write under the lock would block this process's listeners); until `done()` or the deadline. What came is
// taken in even when `done()` holds at once. False when the deadline passed first; true on a stop request too
// (`stop()`), which the caller tells apart.
template <class Take, class Deliver, class Done, class Stop>
bool AwaitNode(Bus& bus, Take take, Deliver deliver, Done done, Stop stop,
               std::chrono::steady_clock::time_point deadline) {
  for (;;) {
    const bool done_before = done();
    const bool came = bus.WaitUntil([&] { return take() || done_before || stop(); },
                                    deadline - std::chrono::steady_clock::now());
    deliver();
    if (done_before || done() || stop()) return true;
    if (!came) return false;
  }
}

template <class PubSubType>
class Writer : public eprosima::fastdds::dds::DataWriterListener {
 public:
  using Sample = typename PubSubType::type;
  Writer(Bus& bus, const std::string& topic, const std::string& profile) : bus_(bus), publisher_(bus.publisher()) {
    writer_ = publisher_->create_datawriter_with_profile(bus.TopicFor(topic, new PubSubType()), profile, this,
                                                         eprosima::fastdds::dds::StatusMask::publication_matched());
    if (!writer_) throw DdsError("cannot create a writer on '" + topic + "' with profile '" + profile + "'");
  }
  ~Writer() override {
    bus_.delay_line().Stop();  // nothing held back may be written through a deleted writer
    writer_->set_listener(nullptr);
    publisher_->delete_datawriter(writer_);
  }
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  // (Fast DDS's write takes a mutable pointer; it only reads the sample.)
  bool Write(const Sample& sample) {
    if (!bus_.delay_line().active()) return writer_->write(const_cast<Sample*>(&sample));
    bus_.delay_line().Defer([writer = writer_, copy = sample]() mutable { writer->write(&copy); });
    return true;
  }
  int matched() const {
    eprosima::fastdds::dds::PublicationMatchedStatus status;
    writer_->get_publication_matched_status(status);
    return status.current_count;
  }
  // Waits up to 2 s until every matched reader has acknowledged what was written: the last samples of a
  // participant about to go (the end of a mission) reach its readers only so.
  void AwaitAcknowledged() const { writer_->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(2, 0)); }
  // Which readers it has matched (Fast DDS 2.9 does not implement get_matched_subscriptions).
  std::set<eprosima::fastdds::dds::InstanceHandle_t> matched_readers() const {
    std::lock_guard<std::mutex> lock(matched_mutex_);
    return matched_readers_;
  }
  // Whether a reader of the participant with this GUID prefix has been matched.
  bool MatchedReaderOf(const eprosima::fastrtps::rtps::GuidPrefix_t& participant) const {
    std::lock_guard<std::mutex> lock(matched_mutex_);
    return std::any_of(matched_readers_.begin(), matched_readers_.end(), [&](const auto& reader) {
      return static_cast<const eprosima::fastrtps::rtps::GUID_t&>(reader).guidPrefix == participant;
    });
  }
  void on_publication_matched(eprosima::fastdds::dds::DataWriter*,
                              const eprosima::fastdds::dds::PublicationMatchedStatus& status) override {
    std::lock_guard<std::mutex> lock(matched_mutex_);
    if (status.current_count_change > 0) {
      matched_readers_.insert(status.last_subscription_handle);
    } else if (status.current_count_change < 0) {
      matched_readers_.erase(status.last_subscription_handle);
    }
  }
  eprosima::fastdds::dds::DataWriter* raw() const { return writer_; }

 private:
  Bus& bus_;
  eprosima::fastdds::dds::Publisher* publisher_;
  eprosima::fastdds::dds::DataWriter* writer_ = nullptr;
  mutable std::mutex matched_mutex_;
  std::set<eprosima::fastdds::dds::InstanceHandle_t> matched_readers_;
};

// Keeps every sample that arrives, in order, with the time it came, until the loop takes it (guarded by the bus's
// mutex).
template <class PubSubType>
class Reader : public eprosima::fastdds::dds::DataReaderListener {
 public:
  using Sample = typename PubSubType::type;
  // A sample as it came: the message itself, and when this process received it (the steady clock).
  struct Received : Sample {
    std::chrono::steady_clock::time_point arrived;
  };
  Reader(Bus& bus, const std::string& topic, const std::string& profile) : bus_(bus), subscriber_(bus.subscriber()) {
    eprosima::fastdds::dds::StatusMask mask = eprosima::fastdds::dds::StatusMask::data_available();
    mask << eprosima::fastdds::dds::StatusMask::requested_deadline_missed();
    reader_ = subscriber_->create_datareader_with_profile(bus.TopicFor(topic, new PubSubType()), profile, this, mask);
    if (!reader_) throw DdsError("cannot create a reader on '" + topic + "' with profile '" + profile + "'");
  }
  ~Reader() override {
    reader_->set_listener(nullptr);
    subscriber_->delete_datareader(reader_);
  }
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  // Listener thread: copy, stamp, queue, and wake the loop once the arrivals it asked for are in. Nothing else.
  void on_data_available(eprosima::fastdds::dds::DataReader* reader) override {
    Sample sample;
    eprosima::fastdds::dds::SampleInfo info;
    bool wake = false;
    while (reader->take_next_sample(&sample, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      const auto now = std::chrono::steady_clock::now();
      std::lock_guard<std::mutex> lock(bus_.mutex());
      queue_.push_back(Received{std::move(sample), now});  // the next take fills it again
      ++arrivals_;
      wake = wake || (wake_after_ > 0 && arrivals_ >= wake_after_);
    }
    if (wake) bus_.Wake();
  }

  // Under the bus's lock: wake the loop's WaitUntil once `count` samples have come from now on (and at every one
  // after that); 0: never for this reader (its samples are taken when another's wake the loop). By default every
  // arrival wakes it. Waking a thread is the dearest part of a delivery on a small host: a loop that needs several
  // samples says how many.
  void WakeAfter(long count) {
    wake_after_ = count;
    arrivals_ = 0;
  }

  // A DEADLINE missed on some instance (a robot, say): counted, for the process to report.
  void on_requested_deadline_missed(eprosima::fastdds::dds::DataReader*,
                                    const eprosima::fastdds::dds::RequestedDeadlineMissedStatus&) override {
    deadline_misses_.fetch_add(1, std::memory_order_relaxed);
  }
  long deadline_misses() const { return deadline_misses_.load(std::memory_order_relaxed); }
  // How many writers it has matched.
  int matched() const {
    eprosima::fastdds::dds::SubscriptionMatchedStatus status;
    reader_->get_subscription_matched_status(status);
    return status.current_count;
  }

  // Under the bus's lock (inside WaitUntil's predicate, or with the lock held).
  std::deque<Received>& queue() { return queue_; }
  eprosima::fastdds::dds::DataReader* raw() const { return reader_; }

 private:
  Bus& bus_;
  eprosima::fastdds::dds::Subscriber* subscriber_;
  eprosima::fastdds::dds::DataReader* reader_ = nullptr;
  std::deque<Received> queue_;
  long arrivals_ = 0;    // since the last WakeAfter
  long wake_after_ = 1;  // see WakeAfter
  std::atomic<long> deadline_misses_{0};
};

}  // namespace caging::dds
