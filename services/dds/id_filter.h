// A content filter cheap enough for the control loop: a reader takes only the samples whose id (the message's
// first member, an unsigned 32-bit key) equals its parameter. The reader's participant filters as samples arrive,
// so its process is not woken for the other robots' samples (every Bus registers the class).
//
// Fast DDS 2.9's own DDS SQL filter deserializes every sample into dynamic data to evaluate it, and needs type
// objects generated for the messages; with it (filtering on the writers' side, as 2.9 does by default) a lockstep
// tick of three robots took 2.5-3.2 ms instead of 1 ms. This one reads four bytes of the serialized sample.
#pragma once

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/topic/TopicDataType.hpp>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace caging::dds {

inline constexpr const char* kIdFilterClass = "CAGING_ID";

// Registers the filter class with a participant; throws DdsError-like std::runtime_error when Fast DDS refuses.
void RegisterIdFilter(eprosima::fastdds::dds::DomainParticipant* participant);

// What a filtered reader asks for: "robot_id = %0" with the id as its parameter.
struct IdFilter {
  std::string expression;               // "<member> = %0", for readers (and DDS tools) to see what it means
  std::vector<std::string> parameters;  // the id, in decimal
};

// The id a serialized sample (CDR with its 4-byte encapsulation header) leads with, if it is long enough.
bool ReadLeadingId(const unsigned char* data, std::uint32_t length, std::uint32_t* id);

// The filter for the samples of robot `id`, checked once against the type: a sample with that id serialized by
// PubSubType must lead with it (robot_id first in the IDL struct), or the filter would select the wrong samples.
template <class PubSubType>
IdFilter OnlyRobot(std::uint32_t id) {
  PubSubType type;
  typename PubSubType::type probe;
  probe.robot_id(id);
  eprosima::fastrtps::rtps::SerializedPayload_t payload(type.getSerializedSizeProvider(&probe)());
  std::uint32_t leading = 0;
  if (!type.serialize(&probe, &payload) || !ReadLeadingId(payload.data, payload.length, &leading) || leading != id) {
    throw std::logic_error(std::string(type.getName()) + ": robot_id is not the first member, it cannot be filtered on");
  }
  return {"robot_id = %0", {std::to_string(id)}};
}

}  // namespace caging::dds
