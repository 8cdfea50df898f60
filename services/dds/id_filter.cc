#include "id_filter.h"

#include <fastdds/dds/topic/IContentFilter.hpp>
#include <fastdds/dds/topic/IContentFilterFactory.hpp>

#include <cstdlib>
#include <cstring>

namespace caging::dds {

namespace fdds = eprosima::fastdds::dds;

bool ReadLeadingId(const unsigned char* data, std::uint32_t length, std::uint32_t* id) {
  if (data == nullptr || length < 8) return false;
  const bool little_endian = (data[1] & 0x01) != 0;  // CDR_LE or PL_CDR_LE: the encapsulation's low bit
  const unsigned char* b = data + 4;
  *id = little_endian ? (std::uint32_t{b[0]} | std::uint32_t{b[1]} << 8 | std::uint32_t{b[2]} << 16 |
                         std::uint32_t{b[3]} << 24)
                      : (std::uint32_t{b[3]} | std::uint32_t{b[2]} << 8 | std::uint32_t{b[1]} << 16 |
                         std::uint32_t{b[0]} << 24);
  return true;
}

namespace {

class IdEquals final : public fdds::IContentFilter {
 public:
  explicit IdEquals(std::uint32_t id) : id_(id) {}
  bool evaluate(const SerializedPayload& payload, const FilterSampleInfo&, const GUID_t&) const override {
    std::uint32_t id = 0;
    return ReadLeadingId(payload.data, payload.length, &id) && id == id_;
  }

 private:
  std::uint32_t id_;
};

bool EndsWithPlaceholder(const char* expression) {
  const char* placeholder = std::strstr(expression, "= %0");
  return placeholder != nullptr && placeholder != expression && std::strlen(placeholder) == 4;
}

// Parses "<member> = %0" with one decimal parameter; anything else is refused (the reader's creation fails).
class IdFilterFactory final : public fdds::IContentFilterFactory {
 public:
  ReturnCode_t create_content_filter(const char*, const char*, const fdds::TopicDataType*, const char* expression,
                                     const ParameterSeq& parameters, fdds::IContentFilter*& filter) override {
    // No expression: an update of the parameters of an existing filter.
    if (expression == nullptr ? filter == nullptr : !EndsWithPlaceholder(expression)) {
      return ReturnCode_t::RETCODE_BAD_PARAMETER;
    }
    if (parameters.length() != 1) return ReturnCode_t::RETCODE_BAD_PARAMETER;
    const char* text = parameters[0];
    char* end = nullptr;
    const unsigned long id = std::strtoul(text, &end, 10);
    if (end == text || *end != '\0' || id > 0xffffffffUL) return ReturnCode_t::RETCODE_BAD_PARAMETER;
    if (filter != nullptr) delete static_cast<IdEquals*>(filter);
    filter = new IdEquals(static_cast<std::uint32_t>(id));
    return ReturnCode_t::RETCODE_OK;
  }
  ReturnCode_t delete_content_filter(const char*, fdds::IContentFilter* filter) override {
    delete static_cast<IdEquals*>(filter);
    return ReturnCode_t::RETCODE_OK;
  }
};

}  // namespace

void RegisterIdFilter(fdds::DomainParticipant* participant) {
  static IdFilterFactory factory;  // stateless: one for every participant of the process
  if (participant->register_content_filter_factory(kIdFilterClass, &factory) != ReturnCode_t::RETCODE_OK) {
    throw std::runtime_error(std::string("cannot register the content filter class ") + kIdFilterClass);
  }
}

}  // namespace caging::dds
