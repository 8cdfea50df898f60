// A thin RAII layer over Fast DDS 2.9 for the services: one participant per process (a Bus), typed writers, and
// typed readers whose listeners only copy samples into a mailbox that the process's own loop drains.
//
// QoS comes from one profile file (deploy/qos/caging_profiles.xml), never from code: a participant profile per
// transport ("caging_shm", "caging_udp") and the endpoint profiles "control" and "announce".
#pragma once

#include <fastdds/dds/core/status/StatusMask.hpp>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/ContentFilteredTopic.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>

#include "id_filter.h"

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

// The steady clock in nanoseconds, for latency stamps.
std::uint64_t NowNs();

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

// One DomainParticipant with a publisher and a subscriber.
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
  // The topic `name` seen through an id filter (id_filter.h), or the whole topic for an empty filter.
  eprosima::fastdds::dds::TopicDescription* TopicFor(const std::string& name, eprosima::fastdds::dds::TopicDataType* type,
                                                     const IdFilter& filter);

  // Wakes the process's loop: readers call it when samples arrive.
  void Notify();
  // Waits until pred() holds (checked under the bus's lock after every arrival, and every 20 ms) or the timeout
  // passes.
  bool WaitUntil(const std::function<bool()>& pred, std::chrono::steady_clock::duration timeout);
  std::mutex& mutex() { return mutex_; }
  DelayLine& delay_line() { return delay_line_; }

 private:
  eprosima::fastdds::dds::DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::Publisher* publisher_ = nullptr;
  eprosima::fastdds::dds::Subscriber* subscriber_ = nullptr;
  std::map<std::string, eprosima::fastdds::dds::Topic*> topics_;
  std::map<std::string, eprosima::fastdds::dds::ContentFilteredTopic*> filtered_topics_;
  std::map<std::string, eprosima::fastdds::dds::TypeSupport> types_;
  std::mutex mutex_;
  std::condition_variable arrived_;
  DelayLine delay_line_;
};

template <class PubSubType>
class Writer {
 public:
  using Sample = typename PubSubType::type;
  Writer(Bus& bus, const std::string& topic, const std::string& profile) : bus_(bus) {
    eprosima::fastdds::dds::DataWriterQos qos;
    if (bus.publisher()->get_datawriter_qos_from_profile(profile, qos) != ReturnCode_t::RETCODE_OK) {
      throw DdsError("no data writer profile '" + profile + "'");
    }
    // The one QoS set in code (the profile file has no element for it): readers apply their id filters
    // themselves. Fast DDS 2.9 filtering on the writer's side sends the filtered-out samples' GAPs late, and a
    // reader must wait for them to deliver in order: a lockstep tick of 12 robots took 21 ms instead of 4.5 ms.
    qos.writer_resource_limits().reader_filters_allocation = eprosima::fastrtps::ResourceLimitedContainerConfig(0, 0, 0);
    writer_ = bus.publisher()->create_datawriter(bus.TopicFor(topic, new PubSubType()), qos);
    if (!writer_) throw DdsError("cannot create a writer on '" + topic + "' with profile '" + profile + "'");
  }
  ~Writer() {
    bus_.delay_line().Stop();  // nothing held back may be written through a deleted writer
    bus_.publisher()->delete_datawriter(writer_);
  }
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  bool Write(Sample& sample) {
    if (!bus_.delay_line().active()) return writer_->write(&sample);
    bus_.delay_line().Defer([writer = writer_, copy = sample]() mutable { writer->write(&copy); });
    return true;
  }
  int matched() const {
    eprosima::fastdds::dds::PublicationMatchedStatus status;
    writer_->get_publication_matched_status(status);
    return status.current_count;
  }
  eprosima::fastdds::dds::DataWriter* raw() const { return writer_; }

 private:
  Bus& bus_;
  eprosima::fastdds::dds::DataWriter* writer_ = nullptr;
};

// Keeps every sample that arrives, in order, until the loop takes it (guarded by the bus's mutex).
template <class PubSubType>
class Reader : public eprosima::fastdds::dds::DataReaderListener {
 public:
  using Sample = typename PubSubType::type;
  Reader(Bus& bus, const std::string& topic, const std::string& profile, const IdFilter& filter = {})
      : bus_(bus) {
    eprosima::fastdds::dds::StatusMask mask = eprosima::fastdds::dds::StatusMask::data_available();
    mask << eprosima::fastdds::dds::StatusMask::requested_deadline_missed();
    reader_ = bus.subscriber()->create_datareader_with_profile(bus.TopicFor(topic, new PubSubType(), filter), profile,
                                                               this, mask);
    if (!reader_) throw DdsError("cannot create a reader on '" + topic + "' with profile '" + profile + "'");
  }
  ~Reader() override {
    reader_->set_listener(nullptr);
    bus_.subscriber()->delete_datareader(reader_);
  }
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  // Listener thread: copy, queue, wake the loop. Nothing else happens here.
  void on_data_available(eprosima::fastdds::dds::DataReader* reader) override {
    Sample sample;
    eprosima::fastdds::dds::SampleInfo info;
    while (reader->take_next_sample(&sample, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      std::lock_guard<std::mutex> lock(bus_.mutex());
      queue_.push_back(sample);
    }
    bus_.Notify();
  }

  // A DEADLINE missed on some instance (a robot, say): counted, for the process to report.
  void on_requested_deadline_missed(eprosima::fastdds::dds::DataReader*,
                                    const eprosima::fastdds::dds::RequestedDeadlineMissedStatus&) override {
    deadline_misses_.fetch_add(1, std::memory_order_relaxed);
  }
  long deadline_misses() const { return deadline_misses_.load(std::memory_order_relaxed); }

  // Under the bus's lock (inside WaitUntil's predicate, or with the lock held).
  std::deque<Sample>& queue() { return queue_; }
  eprosima::fastdds::dds::DataReader* raw() const { return reader_; }

 private:
  Bus& bus_;
  eprosima::fastdds::dds::DataReader* reader_ = nullptr;
  std::deque<Sample> queue_;
  std::atomic<long> deadline_misses_{0};
};

}  // namespace caging::dds
