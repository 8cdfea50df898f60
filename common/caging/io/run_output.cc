#include "caging/io/run_output.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>

namespace caging {

namespace {

std::string Number(double v, const char* format) {
  char buffer[40];
  std::snprintf(buffer, sizeof buffer, format, v);
  return buffer;
}

std::string JsonNumber(double v) {
  if (!std::isfinite(v)) return "null";  // JSON has no infinity; a clearance with nothing to measure is null
  return Number(v, "%.17g");
}

// The length of the well-formed UTF-8 sequence at s[k] (RFC 3629: no overlong form, no surrogate, nothing past
// U+10FFFF), or 0 where there is none.
size_t Utf8SequenceAt(const std::string& s, size_t k) {
  const auto byte = [&](size_t i) { return static_cast<unsigned char>(s[i]); };
  const unsigned char lead = byte(k);
  if (lead < 0x80) return 1;
  size_t length = 0;
  unsigned char low = 0x80, high = 0xBF;  // the range of the second byte
  if (lead >= 0xC2 && lead <= 0xDF) {
    length = 2;
  } else if (lead >= 0xE0 && lead <= 0xEF) {
    length = 3;
    if (lead == 0xE0) low = 0xA0;   // overlong below
    if (lead == 0xED) high = 0x9F;  // surrogates above
  } else if (lead >= 0xF0 && lead <= 0xF4) {
    length = 4;
    if (lead == 0xF0) low = 0x90;   // overlong below
    if (lead == 0xF4) high = 0x8F;  // past U+10FFFF above
  } else {
    return 0;
  }
  if (k + length > s.size() || byte(k + 1) < low || byte(k + 1) > high) return 0;
  for (size_t i = 2; i < length; ++i) {
    if (byte(k + i) < 0x80 || byte(k + i) > 0xBF) return 0;
  }
  return length;
}

// A JSON string: quotes and backslashes escaped, control characters as \u00XX, and a byte that is not part of
// well-formed UTF-8 (a path or a scene name read from a file of another encoding) as U+FFFD, so that the file is
// always valid JSON.
std::string JsonString(const std::string& s) {
  std::string out = "\"";
  for (size_t k = 0; k < s.size();) {
    const char c = s[k];
    const size_t length = Utf8SequenceAt(s, k);
    if (length == 0) {
      out += "\\ufffd";
      ++k;
      continue;
    }
    if (length > 1) {
      out.append(s, k, length);
      k += length;
      continue;
    }
    ++k;
    if (c == '"' || c == '\\') out += '\\';
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
      char escaped[8];
      std::snprintf(escaped, sizeof escaped, "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
      out += escaped;
      continue;
    }
    out += c;
  }
  return out + "\"";
}

void WriteAtomically(const std::filesystem::path& path, const std::string& content) {
  const std::filesystem::path partial = path.string() + ".partial";
  {
    std::ofstream out(partial, std::ios::binary | std::ios::trunc);
    out << content;
    out.flush();
    if (!out) throw std::runtime_error(partial.string() + ": write failed");
  }
  std::filesystem::rename(partial, path);
}

}  // namespace

std::string ProgressLine(const StepRecord& record, const Eigen::Vector2d& goal) {
  char line[160];
  std::snprintf(line, sizeof line, "t=%7.2f s  phase=%-12s  alpha=%.6f  object->goal=%7.3f m\n", record.time_s,
                PhaseName(record.phase), record.alpha, (record.object.position - goal).norm());
  return line;
}

std::string SummaryJson(const MissionSummary& s, bool include_wall_time) {
  std::string j = "{\n";
  auto field = [&j](const std::string& key, const std::string& value) {
    if (j.size() > 2) j += ",\n";
    j += "  " + JsonString(key) + ": " + value;
  };
  field("scene", JsonString(s.scene));
  field("success", s.success ? "true" : "false");
  std::string failures = "[";
  for (size_t k = 0; k < s.failures.size(); ++k) failures += (k ? ", " : "") + JsonString(s.failures[k]);
  field("failures", failures + "]");
  field("agent", JsonString(AgentName(s.agent)));
  field("seed", std::to_string(s.seed));
  field("robots", std::to_string(s.robots));
  field("sim_time_s", JsonNumber(s.sim_time_s));
  field("steps", std::to_string(s.steps));
  field("recorded_steps", std::to_string(s.recorded_steps));
  if (include_wall_time) field("wall_time_s", JsonNumber(s.wall_time_s));
  std::string entries = "{";
  for (int p = 0; p <= kPhaseCount; ++p) {
    entries += std::string(p ? ", " : "") + JsonString(PhaseName(static_cast<PhaseId>(p))) + ": " +
               (s.phase_entry_times_s[p] ? JsonNumber(*s.phase_entry_times_s[p]) : "null");
  }
  field("phase_entry_times_s", entries + "}");
  field("final_object_error_m", JsonNumber(s.final_object_error_m));
  field("final_parking_error_m", JsonNumber(s.final_parking_error_m));
  field("min_robot_obstacle_clearance_m", JsonNumber(s.min_robot_obstacle_clearance_m));
  field("min_obstacle_margin_m", JsonNumber(s.min_obstacle_margin_m));
  field("min_robot_robot_clearance_m", JsonNumber(s.min_robot_robot_clearance_m));
  field("min_robot_object_clearance_m", JsonNumber(s.min_robot_object_clearance_m));
  field("caged_fraction_in_manipulation", JsonNumber(s.caged_fraction_in_manipulation));
  field("manipulation_steps", std::to_string(s.manipulation_steps));
  field("held_steps", std::to_string(s.held_steps));
  std::string faults = "[";
  for (size_t k = 0; k < s.faults.size(); ++k) {
    const FaultReport& f = s.faults[k];
    auto time = [](const std::optional<double>& t) { return t ? JsonNumber(*t) : std::string("null"); };
    faults += std::string(k ? ",\n    " : "\n    ") + "{\"kind\": " + JsonString(ParticipantFaultName(f.kind)) +
              ", \"participant\": " + JsonString(f.participant) + ", \"detail\": " + JsonString(f.detail) +
              ", \"injected_s\": " + JsonNumber(f.injected_s) + ", \"detected_s\": " + time(f.detected_s) +
              ", \"recovered_s\": " + time(f.recovered_s) + "}";
  }
  field("faults", faults + (s.faults.empty() ? "]" : "\n  ]"));
  return j + "\n}\n";
}

void WriteSummary(const std::string& directory, const MissionSummary& summary) {
  WriteAtomically(std::filesystem::path(directory) / "summary.json", SummaryJson(summary));
}

StepLogWriter::StepLogWriter(const std::string& directory, int robots) : robots_(robots) {
  final_path_ = (std::filesystem::path(directory) / "steps.csv").string();
  partial_path_ = final_path_ + ".partial";
  file_ = std::fopen(partial_path_.c_str(), "wb");
  if (!file_) throw std::runtime_error(partial_path_ + ": " + std::strerror(errno));
  // A row of 12 robots is some 2.5 KB: stdio's default buffer would make a write call every other row.
  std::setvbuf(file_, nullptr, _IOFBF, 1 << 20);
  std::string header = "step,t_s,phase,alpha,phase_error,object_x,object_y,object_vx,object_vy";
  for (int i = 0; i < robots; ++i) {
    const std::string r = "r" + std::to_string(i) + "_";
    for (const char* c : {"x", "y", "theta", "u", "v", "omega", "Fx", "Fy", "Mz", "tau0", "tau1", "tau2"}) {
      header += "," + r + c;
    }
  }
  for (int i = 0; i < robots; ++i) {
    const std::string r = "r" + std::to_string(i) + "_";
    for (const char* c : {"obstacle_margin", "collision_margin", "permissible_margin", "circle_error",
                          "regulation_x", "regulation_y", "regulation_theta"}) {
      header += "," + r + c;
    }
  }
  header += ",cooperative_x,cooperative_y,held,object_age\n";
  std::fputs(header.c_str(), file_);
}

StepLogWriter::~StepLogWriter() {
  if (file_) std::fclose(file_);  // an unclosed log stays behind as steps.csv.partial: visibly incomplete
}

void StepLogWriter::Append(const StepRecord& r) {
  line_.clear();
  // std::to_chars with a precision is specified as printf's "%.10g" in the C locale: the same bytes, without
  // printf's cost (a 12-robot row holds some 240 numbers, written once a period by the distributed recorder).
  auto number = [&](double v) {
    char buffer[32];
    const auto end = std::to_chars(buffer, buffer + sizeof buffer, v, std::chars_format::general, 10).ptr;
    line_.append(buffer, end);
  };
  auto put = [&](double v) {
    line_ += ',';
    number(v);
  };
  auto put_if = [&](bool present, double v) {
    line_ += ',';
    if (present) number(v);
  };
  line_ += std::to_string(r.step);
  put(r.time_s);
  line_ += ',';
  line_ += PhaseName(r.phase);
  put(r.alpha);
  put(r.phase_error_norm);
  put(r.object.position.x());
  put(r.object.position.y());
  put(r.object.velocity.x());
  put(r.object.velocity.y());
  for (int i = 0; i < robots_; ++i) {
    for (int k = 0; k < 3; ++k) put(r.pose(3 * i + k));
    for (int k = 0; k < 3; ++k) put(r.body_twist(3 * i + k));
    for (int k = 0; k < 3; ++k) put(r.wrench_requested(3 * i + k));
    for (int k = 0; k < 3; ++k) put(r.wheel_torques(3 * i + k));
  }
  const TaskErrorLog& e = r.errors;
  for (int i = 0; i < robots_; ++i) {
    // A margin of +infinity (nothing to be near) is written as an empty cell too.
    put_if(e.has_obstacle && std::isfinite(e.obstacle_margin(i)), e.has_obstacle ? e.obstacle_margin(i) : 0);
    put_if(e.has_collision && std::isfinite(e.collision_margin(i)), e.has_collision ? e.collision_margin(i) : 0);
    put_if(e.has_permissible && std::isfinite(e.permissible_margin(i)), e.has_permissible ? e.permissible_margin(i) : 0);
    put_if(e.has_circle, e.has_circle ? e.circle(i) : 0);
    for (int k = 0; k < 3; ++k) put_if(e.has_regulation, e.has_regulation ? e.regulation(3 * i + k) : 0);
  }
  put_if(e.has_cooperative, e.cooperative.x());
  put_if(e.has_cooperative, e.cooperative.y());
  line_ += r.held ? ",1," : ",0,";
  line_ += std::to_string(r.object_age);
  line_ += '\n';
  if (std::fwrite(line_.data(), 1, line_.size(), file_) != line_.size()) {
    throw std::runtime_error(partial_path_ + ": write failed");
  }
}

void StepLogWriter::Close() {
  if (!file_) return;
  const bool ok = std::fflush(file_) == 0;
  std::fclose(file_);
  file_ = nullptr;
  if (!ok) throw std::runtime_error(partial_path_ + ": write failed");
  std::filesystem::rename(partial_path_, final_path_);
}

}  // namespace caging
