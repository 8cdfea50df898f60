#include "caging/io/config.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>
#include <google/protobuf/text_format.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "caging/model/caging.h"
#include "caging/config.pb.h"
#include "caging/model/obstacles.h"

namespace caging {

namespace {

namespace pb = ::caging::config;
using google::protobuf::Descriptor;
using google::protobuf::FieldDescriptor;
using google::protobuf::Message;
using google::protobuf::Reflection;
using google::protobuf::TextFormat;

class FirstErrorCollector : public google::protobuf::io::ErrorCollector {
 public:
  explicit FirstErrorCollector(std::string file) : file_(std::move(file)) {}
  void AddError(int line, google::protobuf::io::ColumnNumber column, const std::string& message) override {
    if (!first_.empty()) return;
    first_ = file_ + ":" + std::to_string(line + 1) + ":" + std::to_string(column + 1) + ": " + message;
  }
  void AddWarning(int, google::protobuf::io::ColumnNumber, const std::string&) override {}
  const std::string& first() const { return first_; }

 private:
  std::string file_;
  std::string first_;
};

// A place in the parsed file: a message and where the parser saw its fields.
class Where {
 public:
  Where(const std::string* file, const Message* message, const TextFormat::ParseInfoTree* tree)
      : file_(file), message_(message), tree_(tree) {}

  // "FILE:LINE:COL: " of a field of this message (of its index-th element if repeated), or of the message itself.
  std::string At(const std::string& field, int index = -1) const {
    const FieldDescriptor* fd = message_->GetDescriptor()->FindFieldByName(field);
    if (tree_ && fd) {
      const auto loc = tree_->GetLocation(fd, fd->is_repeated() ? std::max(index, 0) : -1);
      if (loc.line >= 0) return *file_ + ":" + std::to_string(loc.line + 1) + ":" + std::to_string(loc.column + 1) + ": ";
    }
    return *file_ + ": ";
  }
  Where Sub(const std::string& field, int index = -1) const {
    const FieldDescriptor* fd = message_->GetDescriptor()->FindFieldByName(field);
    const Reflection* refl = message_->GetReflection();
    const Message& sub = fd->is_repeated() ? refl->GetRepeatedMessage(*message_, fd, index)
                                           : refl->GetMessage(*message_, fd);
    const TextFormat::ParseInfoTree* subtree =
        tree_ ? tree_->GetTreeForNested(fd, fd->is_repeated() ? index : -1) : nullptr;
    return Where(file_, &sub, subtree);
  }
  bool Has(const std::string& field) const {
    const FieldDescriptor* fd = message_->GetDescriptor()->FindFieldByName(field);
    return message_->GetReflection()->HasField(*message_, fd);
  }
  const std::string& file() const { return *file_; }

 private:
  const std::string* file_;
  const Message* message_;
  const TextFormat::ParseInfoTree* tree_;
};

[[noreturn]] void Fail(const std::string& where, const std::string& what) { throw ConfigError(where + what); }

// A number as a person writes it: "0.01", "1e+06", "3".
std::string Quote(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

// What is wrong with a text that goes into the outputs (summary.json, the recording), or "" if nothing: it must be
// UTF-8 and hold no control character.
std::string TextProblem(const std::string& text) {
  for (size_t k = 0; k < text.size();) {
    const unsigned char c = static_cast<unsigned char>(text[k]);
    if (c < 0x20 || c == 0x7f) return "holds a control character (byte " + std::to_string(c) + " at " + Quote(k) + ")";
    const int length = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xe ? 3 : (c >> 3) == 0x1e ? 4 : 0;
    bool valid = length > 0 && k + length <= text.size();
    for (int b = 1; valid && b < length; ++b) valid = (static_cast<unsigned char>(text[k + b]) >> 6) == 0x2;
    if (!valid) return "is not valid UTF-8 (at byte " + Quote(k) + ")";
    k += length;
  }
  return "";
}

void Require(bool ok, const Where& w, const std::string& field, const std::string& what, int index = -1) {
  if (!ok) Fail(w.At(field, index), field + (index >= 0 ? "[" + std::to_string(index) + "]" : "") + ": " + what);
}

void RequireSection(const Where& w, const std::string& field, const std::string& context) {
  if (!w.Has(field)) Fail(w.At(field), "missing section '" + field + "'" + (context.empty() ? "" : " in " + context));
}

// Every double in the file must be a number: a 'nan' or 'inf' would travel into the run.
void RequireFinite(const Where& w, const Message& m, const std::string& path) {
  const Descriptor* d = m.GetDescriptor();
  const Reflection* refl = m.GetReflection();
  for (int f = 0; f < d->field_count(); ++f) {
    const FieldDescriptor* fd = d->field(f);
    const int count = fd->is_repeated() ? refl->FieldSize(m, fd) : 1;
    for (int i = 0; i < count; ++i) {
      const int index = fd->is_repeated() ? i : -1;
      const std::string name = path + fd->name() + (fd->is_repeated() ? "[" + std::to_string(i) + "]" : "");
      if (fd->cpp_type() == FieldDescriptor::CPPTYPE_DOUBLE) {
        const double v = fd->is_repeated() ? refl->GetRepeatedDouble(m, fd, i) : refl->GetDouble(m, fd);
        if (!std::isfinite(v)) Fail(w.At(fd->name(), index), name + ": must be a finite number");
      } else if (fd->cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE) {
        if (!fd->is_repeated() && !refl->HasField(m, fd)) continue;
        RequireFinite(w.Sub(fd->name(), index),
                      fd->is_repeated() ? refl->GetRepeatedMessage(m, fd, i) : refl->GetMessage(m, fd), name + ".");
      }
    }
  }
}

// `context` names the section the field is in ("phases.formation"), for a missing section's message.
Gains ReadGains(const Where& parent, const std::string& field, const pb::Gains& g, const std::string& context) {
  RequireSection(parent, field, context);
  const Where w = parent.Sub(field);
  Require(g.kp() > 0, w, "kp", "must be positive");
  Require(g.kd() > 0, w, "kd", "must be positive");
  Require(g.max_error_rate() >= 0, w, "max_error_rate", "must not be negative");
  return Gains{g.kp(), g.kd(), g.max_error_rate()};
}

double ReadDistance(const Where& parent, const std::string& field, const pb::Distance& d, double chord) {
  RequireSection(parent, field, "");
  if (d.value_case() == pb::Distance::kMeters) return d.meters();
  if (d.value_case() == pb::Distance::kChords) return d.chords() * chord;
  Fail(parent.At(field), field + ": give 'meters' or 'chords'");
}

InequalitySpec ReadInequality(const Where& parent, const std::string& field, const pb::Inequality& q, double chord,
                              bool allow_zero_minimum, const std::string& context) {
  RequireSection(parent, field, context);
  const Where w = parent.Sub(field);
  InequalitySpec spec;
  spec.params.min_distance_m = ReadDistance(w, "min_distance", q.min_distance(), chord);
  spec.params.activation_distance_m = ReadDistance(w, "activation_distance", q.activation_distance(), chord);
  spec.params.gamma_per_m = q.gamma_per_m();
  Require(allow_zero_minimum ? spec.params.min_distance_m >= 0 : spec.params.min_distance_m > 0, w, "min_distance",
          allow_zero_minimum ? "must not be negative" : "must be positive");
  Require(spec.params.activation_distance_m > spec.params.min_distance_m, w, "activation_distance",
          "must exceed min_distance (" + std::to_string(spec.params.min_distance_m) + " m)");
  Require(q.gamma_per_m() < 0, w, "gamma_per_m", "must be negative (activation ~1 inside the activation distance)");
  spec.gains = ReadGains(w, "gains", q.gains(), context + "." + field);
  return spec;
}

Eigen::Vector2d ReadVec2(const pb::Vec2& v) { return {v.x(), v.y()}; }
Eigen::Vector3d ReadPose(const pb::Pose2& p) { return {p.x(), p.y(), p.theta_rad()}; }

InequalityParams ReadObjectClearance(const Where& parent, const pb::ObjectClearance& c, const InequalitySpec& obstacle,
                                     const std::string& context) {
  RequireSection(parent, "object_avoidance", context);
  const Where w = parent.Sub("object_avoidance");
  Require(c.min_distance_m() > 0, w, "min_distance_m", "must be positive");
  Require(c.activation_distance_m() > c.min_distance_m(), w, "activation_distance_m", "must exceed min_distance_m");
  return InequalityParams{c.min_distance_m(), c.activation_distance_m(), obstacle.params.gamma_per_m};
}

FormationPhaseParams ReadFormation(const Where& phases, const std::string& field, const pb::FormationPhase& p,
                                   double chord) {
  RequireSection(phases, field, "phases");
  const Where w = phases.Sub(field);
  const std::string context = "phases." + field;
  FormationPhaseParams out;
  out.obstacle = ReadInequality(w, "obstacle_avoidance", p.obstacle_avoidance(), chord, false, context);
  out.object = ReadObjectClearance(w, p.object_avoidance(), out.obstacle, context);
  out.collision = ReadInequality(w, "collision_avoidance", p.collision_avoidance(), chord, false, context);
  out.circle = ReadGains(w, "circle", p.circle(), context);
  return out;
}

void ValidatePlacement(const Scene& s, const Where& root) {
  const ObstacleField field(s.obstacles, s.obstacle_height_m);
  const double r = s.robot.body_radius_m;
  const double R = s.object.radius_m;
  auto inside_obstacle = [&](const Eigen::Vector2d& p, double radius) -> int {
    for (int k = 0; k < field.size(); ++k) {
      if (field.Query(k, p).distance_m < radius) return k;
    }
    return -1;
  };
  for (int i = 0; i < s.robots(); ++i) {
    const Eigen::Vector2d p = s.robot_start[i].head<2>();
    const int k = inside_obstacle(p, r);
    Require(k < 0, root, "robot_start", "robot " + std::to_string(i) + " starts inside obstacle '" +
                                            (k >= 0 ? s.obstacles[k].name : "") + "'", i);
    // Inside the avoidance distance the first period's constraint is already violated.
    const double avoid = s.formation.obstacle.params.min_distance_m;
    const int near = inside_obstacle(p, avoid);
    Require(near < 0, root, "robot_start",
            "robot " + std::to_string(i) + " starts within the formation phase's obstacle avoidance distance (" +
                Quote(avoid) + " m) of obstacle '" + (near >= 0 ? s.obstacles[near].name : "") + "'", i);
    for (int j = 0; j < i; ++j) {
      Require((p - s.robot_start[j].head<2>()).norm() >= 2 * r, root, "robot_start",
              "robot " + std::to_string(i) + " starts overlapping robot " + std::to_string(j), i);
    }
    Require((p - s.object_start).norm() >= r + R, root, "robot_start",
            "robot " + std::to_string(i) + " starts overlapping the object", i);
  }
  // A robot can only reach a parking pose the waiting phase's own constraints allow.
  const double park_avoid = s.waiting.obstacle.params.min_distance_m;
  const double park_apart = s.waiting.collision.params.min_distance_m;
  for (int i = 0; i < static_cast<int>(s.parking.size()); ++i) {
    const int k = inside_obstacle(s.parking[i].head<2>(), std::max(r, park_avoid));
    Require(k < 0, root, "parking",
            "parking pose inside obstacle '" + (k >= 0 ? s.obstacles[k].name : "") +
                "' or within the waiting phase's obstacle avoidance distance (" + Quote(park_avoid) + " m) of it",
            i);
    for (int j = 0; j < i; ++j) {
      const double apart = (s.parking[i].head<2>() - s.parking[j].head<2>()).norm();
      Require(apart >= park_apart, root, "parking",
              "parking pose " + std::to_string(i) + " is " + Quote(apart) + " m from parking pose " +
                  std::to_string(j) + ", closer than the waiting phase's collision avoidance distance (" +
                  Quote(park_apart) + " m)",
              i);
    }
    Require((s.parking[i].head<2>() - s.object_goal).norm() >= r + R, root, "parking",
            "parking pose overlaps the object at its goal", i);
  }
  const Where object = root.Sub("object");
  const int start_k = inside_obstacle(s.object_start, R);
  Require(start_k < 0, object, "start", "the object starts overlapping obstacle '" +
                                            (start_k >= 0 ? s.obstacles[start_k].name : "") + "'");
  const int goal_k = inside_obstacle(s.object_goal, R);
  Require(goal_k < 0, object, "goal", "the object's goal overlaps obstacle '" +
                                          (goal_k >= 0 ? s.obstacles[goal_k].name : "") + "'");
}

Scene Convert(const pb::Scene& m, const Where& root) {
  RequireFinite(root, m, "");
  Scene s;
  const std::string name_problem = TextProblem(m.name());
  Require(name_problem.empty(), root, "name", name_problem);
  s.name = m.name();
  for (const char* section : {"mission", "robot", "object", "contact", "phases", "hierarchy", "agent"}) {
    RequireSection(root, section, "the scene");
  }

  const Where mission = root.Sub("mission");
  const pb::Mission& mi = m.mission();
  Require(mi.dt_s() > 0, mission, "dt_s", "must be positive");
  Require(mi.max_sim_time_s() > 0, mission, "max_sim_time_s", "must be positive");
  Require(mi.dt_s() <= mi.max_sim_time_s(), mission, "dt_s",
          "must not exceed max_sim_time_s (" + Quote(mi.max_sim_time_s()) + " s): the run would have no period");
  const double periods = mi.max_sim_time_s() / mi.dt_s();
  Require(periods <= kMaxScenePeriods, mission, "max_sim_time_s",
          (std::isfinite(periods) ? "asks for " + Quote(periods) + " control periods"
                                  : std::string("asks for more control periods than a number holds")) +
              " (max_sim_time_s / dt_s), more than the " + Quote(kMaxScenePeriods) + " a run may have");
  Require(mi.formation_radius_m() > 0, mission, "formation_radius_m", "must be positive");
  Require(mi.parking_tolerance_m() > 0, mission, "parking_tolerance_m", "must be positive");
  Require(mi.parking_heading_tolerance_rad() > 0, mission, "parking_heading_tolerance_rad", "must be positive");
  Require(mi.rest_speed_m_s() > 0, mission, "rest_speed_m_s", "must be positive");
  Require(mi.obstacle_clearance_tolerance_m() >= 0, mission, "obstacle_clearance_tolerance_m",
          "must not be negative");
  s.dt_s = mi.dt_s();
  s.max_sim_time_s = mi.max_sim_time_s();
  s.formation_radius_m = mi.formation_radius_m();
  s.parking_tolerance_m = mi.parking_tolerance_m();
  s.parking_heading_tolerance_rad = mi.parking_heading_tolerance_rad();
  s.rest_speed_m_s = mi.rest_speed_m_s();
  s.obstacle_clearance_tolerance_m = mi.obstacle_clearance_tolerance_m();

  const Where robot = root.Sub("robot");
  const pb::RobotModel& ro = m.robot();
  for (const char* f : {"mass_kg", "body_inertia_kgm2", "body_radius_m", "wheel_distance_m", "wheel_radius_m",
                        "max_wheel_torque_nm"}) {
    const FieldDescriptor* fd = ro.GetDescriptor()->FindFieldByName(f);
    Require(ro.GetReflection()->GetDouble(ro, fd) > 0, robot, f, "must be positive");
  }
  Require(ro.wheel_inertia_kgm2() >= 0, robot, "wheel_inertia_kgm2", "must not be negative");
  s.robot = RobotParams{ro.mass_kg(), ro.body_inertia_kgm2(), ro.wheel_inertia_kgm2(), ro.body_radius_m(),
                        ro.wheel_distance_m(), ro.wheel_radius_m(), ro.max_wheel_torque_nm()};

  Require(m.robot_start_size() >= 3, root, "robot_start",
          "at least 3 robots are needed to cage an object, the file has " + std::to_string(m.robot_start_size()));
  Require(m.robot_start_size() <= kMaxSceneRobots, root, "robot_start",
          "at most " + std::to_string(kMaxSceneRobots) + " robots (the controller's memory grows as robots^3), the "
          "file has " + std::to_string(m.robot_start_size()), kMaxSceneRobots);
  for (const auto& p : m.robot_start()) s.robot_start.push_back(ReadPose(p));
  Require(m.parking_size() == m.robot_start_size(), root, "parking",
          "needs one pose per robot: " + std::to_string(m.robot_start_size()) + " robots, " +
              std::to_string(m.parking_size()) + " parking poses");
  for (const auto& p : m.parking()) s.parking.push_back(ReadPose(p));

  const Where object = root.Sub("object");
  const pb::CagedObject& ob = m.object();
  RequireSection(object, "start", "object");
  RequireSection(object, "goal", "object");
  Require(ob.radius_m() > 0, object, "radius_m", "must be positive");
  Require(ob.mass_kg() > 0, object, "mass_kg", "must be positive");
  Require(ob.friction_coefficient() >= 0, object, "friction_coefficient", "must not be negative");
  Require(ob.goal_tolerance_m() > 0, object, "goal_tolerance_m", "must be positive");
  s.object = ObjectParams{ob.radius_m(), ob.mass_kg(), ob.friction_coefficient()};
  s.object_start = ReadVec2(ob.start());
  s.object_goal = ReadVec2(ob.goal());
  s.goal_tolerance_m = ob.goal_tolerance_m();
  const int n = s.robots();
  // The robots must fit on the formation circle side by side before any object can be caged there.
  const double chord = 2 * s.formation_radius_m * std::sin(M_PI / n);
  Require(chord >= 2 * s.robot.body_radius_m, root.Sub("robot"), "body_radius_m",
          Quote(n) + " robots of radius " + Quote(s.robot.body_radius_m) + " m do not fit side by side on the "
          "formation circle of radius " + Quote(s.formation_radius_m) + " m (neighbours " + Quote(chord) +
              " m apart, centre to centre)");
  if (!CircleFormationCages(s.formation_radius_m, s.object.radius_m, s.robot.body_radius_m, n)) {
    const double r = s.robot.body_radius_m, rho = s.formation_radius_m;
    std::ostringstream what;
    what << "an object of radius " << s.object.radius_m << " m cannot be caged by " << n
         << " robots of radius " << r << " m on a circle of radius " << rho << " m: it needs a radius in ("
         << rho * std::sin(M_PI / n) - r << ", " << rho - r << ") m";
    Require(false, object, "radius_m", what.str());
  }

  Require(m.obstacle_height_m() > 0, root, "obstacle_height_m", "must be positive");
  s.obstacle_height_m = m.obstacle_height_m();
  for (int k = 0; k < m.obstacle_size(); ++k) {
    const pb::Obstacle& o = m.obstacle(k);
    const Where w = root.Sub("obstacle", k);
    ObstacleSpec spec;
    spec.name = o.name().empty() ? "obstacle " + std::to_string(k) : o.name();
    const std::string name_problem = TextProblem(o.name());
    Require(name_problem.empty(), w, "name", name_problem);
    if (o.has_cylinder()) {
      const Where c = w.Sub("cylinder");
      Require(o.cylinder().radius_m() > 0, c, "radius_m", "must be positive (obstacle '" + spec.name + "')");
      spec.kind = ObstacleSpec::Kind::kCylinder;
      spec.cylinder = CylinderShape{ReadVec2(o.cylinder().center()), o.cylinder().radius_m()};
    } else if (o.has_box()) {
      const Where b = w.Sub("box");
      Require(o.box().half_length_x_m() > 0, b, "half_length_x_m", "must be positive (obstacle '" + spec.name + "')");
      Require(o.box().half_length_y_m() > 0, b, "half_length_y_m", "must be positive (obstacle '" + spec.name + "')");
      spec.kind = ObstacleSpec::Kind::kBox;
      spec.box = BoxShape{ReadVec2(o.box().center()), o.box().half_length_x_m(), o.box().half_length_y_m(),
                          o.box().yaw_rad()};
    } else {
      Fail(root.At("obstacle", k), "obstacle[" + std::to_string(k) + "]: give a 'cylinder' or a 'box'");
    }
    s.obstacles.push_back(spec);
  }

  const Where contact = root.Sub("contact");
  const pb::Contact& co = m.contact();
  Require(co.stiffness_n_per_m() > 0, contact, "stiffness_n_per_m", "must be positive");
  Require(co.damping_ns_per_m() >= 0, contact, "damping_ns_per_m", "must not be negative");
  Require(co.substeps() >= 1 && co.substeps() <= 1000, contact, "substeps", "must lie in [1, 1000]");
  Require(co.overlap_tolerance_m() >= 0, contact, "overlap_tolerance_m", "must not be negative");
  s.contact = ContactParams{co.stiffness_n_per_m(), co.damping_ns_per_m(), static_cast<int>(co.substeps()),
                            co.overlap_tolerance_m()};

  const Where phases = root.Sub("phases");
  const pb::Phases& ph = m.phases();
  const double phase_chord = s.chord_m();
  s.formation = ReadFormation(phases, "formation", ph.formation(), phase_chord);
  s.grip = ReadFormation(phases, "grip", ph.grip(), phase_chord);
  RequireSection(phases, "manipulation", "phases");
  const Where manip = phases.Sub("manipulation");
  const pb::ManipulationPhase& mp = ph.manipulation();
  const std::string in_manip = "phases.manipulation";
  s.manipulation.obstacle =
      ReadInequality(manip, "obstacle_avoidance", mp.obstacle_avoidance(), phase_chord, false, in_manip);
  s.manipulation.collision =
      ReadInequality(manip, "collision_avoidance", mp.collision_avoidance(), phase_chord, false, in_manip);
  Require(mp.permissible_radius_m() > 0, manip, "permissible_radius_m", "must be positive");
  s.manipulation.permissible_radius_m = mp.permissible_radius_m();
  s.manipulation.permissible =
      ReadInequality(manip, "permissible_region", mp.permissible_region(), phase_chord, true, in_manip);
  s.manipulation.cooperative = ReadGains(manip, "cooperative_regulation", mp.cooperative_regulation(), in_manip);
  RequireSection(phases, "waiting", "phases");
  const Where wait = phases.Sub("waiting");
  const pb::WaitingPhase& wp = ph.waiting();
  const std::string in_wait = "phases.waiting";
  s.waiting.obstacle = ReadInequality(wait, "obstacle_avoidance", wp.obstacle_avoidance(), phase_chord, false, in_wait);
  s.waiting.object = ReadObjectClearance(wait, wp.object_avoidance(), s.waiting.obstacle, in_wait);
  s.waiting.collision =
      ReadInequality(wait, "collision_avoidance", wp.collision_avoidance(), phase_chord, false, in_wait);
  s.waiting.regulation = ReadGains(wait, "individual_regulation", wp.individual_regulation(), in_wait);
  Require(ph.null_space_damping_per_s() >= 0, phases, "null_space_damping_per_s", "must not be negative");
  s.null_space_damping_per_s = ph.null_space_damping_per_s();
  s.compensate_contact_forces = ph.compensate_contact_forces();

  const Where hierarchy = root.Sub("hierarchy");
  const pb::Hierarchy& hi = m.hierarchy();
  Require(hi.rank_tolerance() > 0 && hi.rank_tolerance() < 1, hierarchy, "rank_tolerance", "must lie in (0, 1)");
  Require(hi.damping() > 0 && hi.damping() < 1, hierarchy, "damping", "must lie in (0, 1)");
  Require(hi.min_activation() > 0 && hi.min_activation() < 0.5, hierarchy, "min_activation", "must lie in (0, 0.5)");
  s.hierarchy = HierarchyParams{hi.rank_tolerance(), hi.damping(), hi.min_activation()};

  const Where agent = root.Sub("agent");
  const pb::Agent& ag = m.agent();
  Require(ag.p_stay() > 0 && ag.p_stay() < 1, agent, "p_stay", "must lie in (0, 1)");
  Require(ag.fsm_alpha_threshold() > 0 && ag.fsm_alpha_threshold() < 1, agent, "fsm_alpha_threshold",
          "must lie in (0, 1)");
  s.agent = AgentParams{ag.p_stay(), ag.fsm_alpha_threshold(), ag.default_seed()};

  ValidatePlacement(s, root);
  return s;
}

}  // namespace

Scene ParseScene(const std::string& text, const std::string& file) {
  if (text.rfind("\xEF\xBB\xBF", 0) == 0) {
    throw ConfigError(file + ":1:1: the file starts with a UTF-8 byte-order mark; save it without one");
  }
  pb::Scene message;
  TextFormat::Parser parser;
  FirstErrorCollector errors(file);
  TextFormat::ParseInfoTree tree;
  parser.RecordErrorsTo(&errors);
  parser.WriteLocationsTo(&tree);
  if (!parser.ParseFromString(text, &message)) {
    throw ConfigError(errors.first().empty() ? file + ": could not be parsed" : errors.first());
  }
  Scene scene = Convert(message, Where(&file, &message, &tree));
  std::string canonical;
  google::protobuf::io::StringOutputStream stream(&canonical);
  google::protobuf::io::CodedOutputStream coded(&stream);
  coded.SetSerializationDeterministic(true);
  message.SerializeToCodedStream(&coded);
  coded.Trim();
  std::uint64_t hash = 0xcbf29ce484222325ULL;
  for (unsigned char c : canonical) hash = (hash ^ c) * 0x100000001b3ULL;
  scene.digest = hash;
  return scene;
}

Scene LoadScene(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path + ": cannot be opened for reading");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw ConfigError(path + ": read error");
  return ParseScene(text.str(), path);
}

}  // namespace caging
