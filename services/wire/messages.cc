#include "wire/messages.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "caging/io/command_line.h"

namespace caging::wire {

namespace {

// Into a sequence that keeps its storage.
template <class Vector>
void Assign(const Vector& v, std::vector<double>* into) {
  into->assign(v.data(), v.data() + v.size());
}
template <class Vector>
void AssignIf(bool present, const Vector& v, std::vector<double>* into) {
  if (present) {
    Assign(v, into);
  } else {
    into->clear();
  }
}

Eigen::VectorXd FromVector(const std::vector<double>& v) {
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

template <class Numbers>
bool AllFinite(const Numbers& numbers) {
  for (double x : numbers) {
    if (!std::isfinite(x)) return false;
  }
  return true;
}

}  // namespace

std::uint64_t NowNs() {
  return static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
          .count());
}

Mode ParseMode(const std::string& text) {
  if (text == "lockstep") return Mode::kLockstep;
  if (text == "realtime") return Mode::kRealtime;
  throw UsageError("--mode must be 'lockstep' or 'realtime', got '" + text + "'");
}

msg::RobotState ToMessage(int robot, std::uint64_t tick, const TeamState& team, const Eigen::Vector3d& applied,
                          std::uint64_t stamp_ns) {
  msg::RobotState m;
  m.robot_id(static_cast<uint32_t>(robot));
  m.tick(tick);
  for (int k = 0; k < 3; ++k) {
    m.q()[k] = team.q(3 * robot + k);
    m.qdot()[k] = team.qdot(3 * robot + k);
    m.applied_wheel_torques()[k] = applied(k);
  }
  m.stamp_ns(stamp_ns);
  return m;
}

void FromMessage(const msg::RobotState& m, TeamState* team) {
  const int i = static_cast<int>(m.robot_id());
  for (int k = 0; k < 3; ++k) {
    team->q(3 * i + k) = m.q()[k];
    team->qdot(3 * i + k) = m.qdot()[k];
  }
}

msg::TeamMeasurement ToMessage(std::uint64_t tick, const std::vector<msg::RobotState>& states, const ObjectState& object,
                               const ProximityTable& table, const Eigen::VectorXd& contact_force, std::uint32_t replica,
                               std::uint32_t term, std::uint64_t stamp_ns) {
  msg::TeamMeasurement m;
  ToMessage(tick, states, object, table, contact_force, replica, term, stamp_ns, &m);
  return m;
}

void ToMessage(std::uint64_t tick, const std::vector<msg::RobotState>& states, const ObjectState& object,
               const ProximityTable& table, const Eigen::VectorXd& contact_force, std::uint32_t replica,
               std::uint32_t term, std::uint64_t stamp_ns, msg::TeamMeasurement* m) {
  m->tick(tick);
  m->replica(replica);
  m->term(term);
  m->states() = states;
  SetWorld(object, contact_force, m);
  m->obstacles(static_cast<uint32_t>(table.obstacles()));
  m->proximities().resize(static_cast<size_t>(table.robots() * table.obstacles()));
  for (int i = 0; i < table.robots(); ++i) {
    for (int k = 0; k < table.obstacles(); ++k) {
      const Proximity& p = table.at(i, k);
      msg::Proximity& w = m->proximities()[static_cast<size_t>(i * table.obstacles() + k)];
      w.distance_m(p.distance_m);
      w.nearest_point({p.nearest_point.x(), p.nearest_point.y()});
      w.normal({p.normal.x(), p.normal.y()});
      w.radius_of_curvature_m(std::isinf(p.radius_of_curvature_m) ? -1.0 : p.radius_of_curvature_m);
    }
  }
  m->stamp_ns(stamp_ns);
}

void FromMessage(const msg::TeamMeasurement& m, ProximityTable* table, Eigen::VectorXd* contact_force) {
  for (int i = 0; i < table->robots(); ++i) {
    for (int k = 0; k < table->obstacles(); ++k) {
      const msg::Proximity& w = m.proximities()[static_cast<size_t>(i * table->obstacles() + k)];
      Proximity& p = table->at(i, k);
      p.distance_m = w.distance_m();
      p.nearest_point = Eigen::Vector2d(w.nearest_point()[0], w.nearest_point()[1]);
      p.normal = Eigen::Vector2d(w.normal()[0], w.normal()[1]);
      p.radius_of_curvature_m =
          w.radius_of_curvature_m() < 0 ? std::numeric_limits<double>::infinity() : w.radius_of_curvature_m();
    }
    contact_force->segment<3>(3 * i) = Eigen::Vector3d(m.contact_force()[2 * i], m.contact_force()[2 * i + 1], 0.0);
  }
}

msg::StepStatus ToStatus(std::uint64_t tick, const Lead& coordinator, const StepRecord& r, PhaseId next,
                         const MissionOutcome& outcome) {
  msg::StepStatus m;
  ToStatus(tick, coordinator, r, next, outcome, &m);
  return m;
}

void ToStatus(std::uint64_t tick, const Lead& coordinator, const StepRecord& r, PhaseId next,
              const MissionOutcome& outcome, msg::StepStatus* m) {
  m->tick(tick);
  m->coordinator_id(coordinator.member);
  m->coordinator_term(coordinator.term);
  m->finished(false);
  m->phase(static_cast<uint8_t>(r.phase));
  m->next_phase(static_cast<uint8_t>(next));
  m->alpha(r.alpha);
  m->phase_error(r.phase_error_norm);
  Assign(r.wrench_requested, &m->wrench_requested());
  Assign(r.wheel_torques, &m->wheel_torques());
  const TaskErrorLog& e = r.errors;
  // An empty sequence: the task is not in the phase.
  AssignIf(e.has_obstacle, e.obstacle_margin, &m->obstacle_margin());
  AssignIf(e.has_collision, e.collision_margin, &m->collision_margin());
  AssignIf(e.has_permissible, e.permissible_margin, &m->permissible_margin());
  AssignIf(e.has_circle, e.circle, &m->circle());
  AssignIf(e.has_cooperative, e.cooperative, &m->cooperative());
  AssignIf(e.has_regulation, e.regulation, &m->regulation());
  m->parking_slots().assign(outcome.parking_slots.begin(), outcome.parking_slots.end());
  m->held(r.held);
  for (int p = 0; p <= kPhaseCount; ++p) {
    m->entry_times_s()[p] = outcome.entry_times_s[p] ? *outcome.entry_times_s[p] : -1.0;
  }
  m->missing_robots().clear();
  m->environment_missing(false);
  m->late_robots().clear();
}

void FromStatus(const msg::StepStatus& m, StepRecord* r) {
  r->step = static_cast<long>(m.tick());
  r->phase = static_cast<PhaseId>(m.phase());
  r->alpha = m.alpha();
  r->phase_error_norm = m.phase_error();
  r->wrench_requested = FromVector(m.wrench_requested());
  r->wheel_torques = FromVector(m.wheel_torques());
  r->held = m.held();
  TaskErrorLog& e = r->errors;
  e = TaskErrorLog{};
  e.has_obstacle = !m.obstacle_margin().empty();
  e.has_collision = !m.collision_margin().empty();
  e.has_permissible = !m.permissible_margin().empty();
  e.has_circle = !m.circle().empty();
  e.has_cooperative = !m.cooperative().empty();
  e.has_regulation = !m.regulation().empty();
  if (e.has_obstacle) e.obstacle_margin = FromVector(m.obstacle_margin());
  if (e.has_collision) e.collision_margin = FromVector(m.collision_margin());
  if (e.has_permissible) e.permissible_margin = FromVector(m.permissible_margin());
  if (e.has_circle) e.circle = FromVector(m.circle());
  if (e.has_cooperative) e.cooperative = Eigen::Vector2d(m.cooperative()[0], m.cooperative()[1]);
  if (e.has_regulation) e.regulation = FromVector(m.regulation());
}

MissionOutcome OutcomeFromStatus(const msg::StepStatus& m, AgentKind agent, std::uint64_t seed, double dt_s) {
  MissionOutcome o;
  o.agent = agent;
  o.seed = seed;
  o.steps = static_cast<long>(m.tick());
  o.time_s = o.steps * dt_s;
  o.phase = static_cast<PhaseId>(m.phase());
  for (int p = 0; p <= kPhaseCount; ++p) {
    if (m.entry_times_s()[p] >= 0) o.entry_times_s[p] = m.entry_times_s()[p];
  }
  o.parking_slots.assign(m.parking_slots().begin(), m.parking_slots().end());
  return o;
}

std::optional<int> PeriodsBefore(const msg::TeamMeasurement& m, const std::vector<msg::RobotState>& newest,
                                 const std::vector<bool>& reported, double dt_s) {
  std::optional<int> fewest;
  for (size_t i = 0; i < reported.size() && i < m.states().size(); ++i) {
    if (!reported[i]) continue;
    const auto apart_ns = static_cast<std::int64_t>(newest[i].stamp_ns() - m.states()[i].stamp_ns());  // signed
    const int periods = static_cast<int>(std::lround(static_cast<double>(apart_ns) / (dt_s * 1e9)));
    if (!fewest || periods < *fewest) fewest = periods;
  }
  return fewest;
}

const char* WhatIsWrong(const msg::TeamCommand& c, int robots) {
  if (c.wheel_torques().size() != static_cast<size_t>(3 * robots) || c.state_stamps_ns().size() != static_cast<size_t>(robots) ||
      c.contact_force().size() != static_cast<size_t>(2 * robots)) {
    return "for a team of another size";
  }
  return AllFinite(c.wheel_torques()) && AllFinite(c.contact_force()) && AllFinite(c.object_position()) &&
                 AllFinite(c.object_velocity())
             ? nullptr
             : "not finite";
}

const char* WhatIsWrong(const msg::TeamMeasurement& m, int robots, int obstacles) {
  if (m.obstacles() != static_cast<uint32_t>(obstacles) || m.proximities().size() != static_cast<size_t>(robots * obstacles) ||
      m.contact_force().size() != static_cast<size_t>(2 * robots) || m.states().size() != static_cast<size_t>(robots)) {
    return "for a team of another size";
  }
  for (size_t i = 0; i < m.states().size(); ++i) {
    if (m.states()[i].robot_id() != i) return "robot states out of order";
    if (!IsFinite(m.states()[i])) return "not finite";
  }
  if (!AllFinite(m.contact_force()) || !AllFinite(m.object_position()) || !AllFinite(m.object_velocity())) {
    return "not finite";
  }
  for (const msg::Proximity& p : m.proximities()) {
    if (!std::isfinite(p.distance_m()) || !AllFinite(p.nearest_point()) || !AllFinite(p.normal()) ||
        !std::isfinite(p.radius_of_curvature_m())) {
      return "not finite";
    }
  }
  return nullptr;
}

bool IsFinite(const msg::RobotState& s) { return AllFinite(s.q()) && AllFinite(s.qdot()); }

}  // namespace caging::wire
