#include "caging/mission/fault_spec.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>

namespace caging {

namespace {

// A finite, non-negative decimal number, or a FaultSpecError naming `what`.
double Number(const std::string& spec, const std::string& what, const std::string& text) {
  const char* begin = text.c_str();
  char* end = nullptr;
  errno = 0;
  const double value = std::strtod(begin, &end);
  if (text.empty() || end != begin + text.size() || errno == ERANGE || !std::isfinite(value) || value < 0) {
    throw FaultSpecError("fault '" + spec + "': " + what + " must be a finite number >= 0, got '" + text + "'");
  }
  return value;
}

}  // namespace

bool IsMeasurementFault(ParticipantFault kind) {
  return kind == ParticipantFault::kDrop || kind == ParticipantFault::kStale || kind == ParticipantFault::kSpurious;
}

std::optional<int> MeasuredRobot(const std::string& target) {
  if (target == "robots") return -1;
  return RobotNamed(target);
}

FaultSpec ParseFaultSpec(const std::string& text) {
  using K = ParticipantFault;
  FaultSpec f;
  f.text = text;
  const auto fail = [&](const std::string& what) { return FaultSpecError("fault '" + text + "': " + what); };
  const size_t colon = text.find(':');
  if (colon == std::string::npos) throw fail("expected KIND:TARGET[@T][+DURATION][=VALUE][,KEY=VALUE]...");
  const std::string kind = text.substr(0, colon);
  const std::optional<ParticipantFault> named = ParticipantFaultNamed(kind);
  if (!named || *named == K::kCrash) {
    throw fail("unknown kind '" + kind + "' (kill, freeze, delay, spin, drop, stale, spurious)");
  }
  f.kind = *named;
  std::string rest = text.substr(colon + 1);
  // Right to left: ,KEY=VALUE..., =VALUE, +DURATION, @T.
  const auto take = [&](char mark) -> std::optional<std::string> {
    const size_t at = rest.find(mark);
    if (at == std::string::npos) return std::nullopt;
    std::string tail = rest.substr(at + 1);
    rest = rest.substr(0, at);
    return tail;
  };
  const std::optional<std::string> options = take(',');
  const std::optional<std::string> value = take('=');
  const std::optional<std::string> duration = take('+');
  const std::optional<std::string> at = take('@');
  f.target = rest;
  if (f.target.empty()) throw fail("names no target");
  if (at) f.at_s = Number(text, "the time", *at);
  if (duration) f.duration_s = Number(text, "the duration", *duration);
  if (value) f.value = Number(text, "the value", *value);
  bool has_sigma_xy = false, has_sigma_theta = false;
  if (options) {
    if (f.kind != K::kSpurious) throw fail(kind + " takes no KEY=VALUE");
    size_t start = 0;
    while (start <= options->size()) {
      const size_t comma = std::min(options->find(',', start), options->size());
      const std::string item = options->substr(start, comma - start);
      const size_t equals = item.find('=');
      const std::string key = item.substr(0, equals);
      if (equals == std::string::npos) throw fail("expected KEY=VALUE, got '" + item + "'");
      bool& given = key == "sigma_xy" ? has_sigma_xy : has_sigma_theta;
      if (key != "sigma_xy" && key != "sigma_theta") throw fail("unknown key '" + key + "' (sigma_xy, sigma_theta)");
      if (given) throw fail(key + " given twice");
      given = true;
      (key == "sigma_xy" ? f.sigma_xy_m : f.sigma_theta_rad) = Number(text, key, item.substr(equals + 1));
      start = comma + 1;
    }
  }
  if (f.kind == K::kKill && duration) throw fail("kill takes no +DURATION");
  if (f.kind != K::kKill && !(f.duration_s > 0)) throw fail(kind + " needs +DURATION > 0");
  const bool valued = f.kind == K::kDelay || f.kind == K::kDrop || f.kind == K::kSpurious;
  if (!valued && value) throw fail(kind + " takes no =VALUE");
  if (f.kind == K::kDelay && !(f.value > 0)) throw fail("delay needs =SECONDS > 0");
  if ((f.kind == K::kDrop || f.kind == K::kSpurious) && !(f.value > 0 && f.value <= 1)) {
    throw fail(kind + " needs =PROBABILITY in (0, 1]");
  }
  if (f.kind == K::kSpurious && !(has_sigma_xy && has_sigma_theta)) throw fail("spurious needs sigma_xy and sigma_theta");
  if (IsMeasurementFault(f.kind) && !MeasuredRobot(f.target)) {
    throw fail(kind + " names the robot whose states are faulted (robot-K, or robots for every one), not '" +
               f.target + "'");
  }
  return f;
}

std::string FaultNumber(double value) {
  char buffer[32];
  const std::to_chars_result written = std::to_chars(buffer, buffer + sizeof buffer, value);  // the shortest
  return std::string(buffer, written.ptr);
}

}  // namespace caging
