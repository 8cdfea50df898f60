// Unit tests of the scene loader (config.h): the shipped paper scene parses and resolves its chord-relative
// distances, and each kind of bad input is refused with the file name, the offending field's line and its name.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "caging/io/config.h"
#include "test_files.h"

namespace caging {
namespace {

using testing::ConfigPath;

const char kName[] = "my_scene.textproto";

std::string PaperText() {
  std::ifstream in(ConfigPath("paper_scene.textproto"));
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// The text with `from` (which must occur exactly once) replaced by `to`.
std::string Replace(const std::string& text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << "'" << from << "' not in the scene";
  EXPECT_EQ(text.find(from, at + 1), std::string::npos) << "'" << from << "' occurs more than once";
  if (at == std::string::npos) return text;
  return text.substr(0, at) + to + text.substr(at + from.size());
}

// The position of `field` (e.g. "radius_m:") after the first `anchor` (e.g. "object {").
size_t FieldAfter(const std::string& text, const std::string& anchor, const std::string& field) {
  const size_t a = text.find(anchor);
  EXPECT_NE(a, std::string::npos) << anchor;
  const size_t f = text.find(field, a == std::string::npos ? 0 : a);
  EXPECT_NE(f, std::string::npos) << field << " after " << anchor;
  return f;
}

// The number written after `field` (after `anchor`), read from the text: the expectation follows the file.
double NumberAfter(const std::string& text, const std::string& anchor, const std::string& field) {
  const size_t f = FieldAfter(text, anchor, field);
  return f == std::string::npos ? NAN : std::stod(text.substr(f + field.size()));
}

// The text with the value of `field` (after `anchor`) replaced by `value`.
std::string SetField(const std::string& text, const std::string& anchor, const std::string& field,
                     const std::string& value) {
  const size_t f = FieldAfter(text, anchor, field);
  if (f == std::string::npos) return text;
  size_t begin = f + field.size();
  while (text[begin] == ' ') ++begin;
  size_t end = begin;
  while (end < text.size() && text[end] != ' ' && text[end] != '\n' && text[end] != '}') ++end;
  return text.substr(0, begin) + value + text.substr(end);
}

// The k-th line starting with `prefix` (k from 0), without its newline.
std::string LineStartingWith(const std::string& text, const std::string& prefix, int k) {
  size_t at = 0;
  for (int found = -1;; ++at) {
    at = text.find("\n" + prefix, at);
    EXPECT_NE(at, std::string::npos) << prefix << " #" << k;
    if (at == std::string::npos) return "";
    if (++found == k) break;
  }
  const size_t end = text.find('\n', at + 1);
  return text.substr(at + 1, end - at - 1);
}

// 1-based line of the first occurrence of `marker` in `text`, counted here independently of the parser.
int LineOf(const std::string& text, const std::string& marker) {
  const size_t at = text.find(marker);
  EXPECT_NE(at, std::string::npos) << marker;
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(at), '\n'));
}

// Parses `text`, expecting a ConfigError; returns its message.
std::string ErrorOf(const std::string& text) {
  try {
    ParseScene(text, kName);
  } catch (const ConfigError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not a ConfigError: " << e.what();
    return "";
  }
  ADD_FAILURE() << "accepted";
  return "";
}

// The message names the file and the line ("my_scene.textproto:LINE:") and contains `field`.
void ExpectError(const std::string& text, int line, const std::string& field) {
  const std::string message = ErrorOf(text);
  const std::string where = std::string(kName) + ":" + std::to_string(line) + ":";
  EXPECT_NE(message.find(where), std::string::npos) << "expected '" << where << "' in: " << message;
  EXPECT_NE(message.find(field), std::string::npos) << "expected '" << field << "' in: " << message;
}

TEST(Config, PaperSceneParsesAndResolvesChords) {
  const std::string text = PaperText();
  const Scene s = ParseScene(text, kName);
  EXPECT_EQ(s.name, "paper_scene");
  EXPECT_EQ(s.robots(), 3);
  EXPECT_DOUBLE_EQ(s.dt_s, 0.01);             // the paper's
  EXPECT_DOUBLE_EQ(s.formation_radius_m, 2.5);  // the paper's
  const double chord = 2 * 2.5 * std::sin(M_PI / 3);  // 2.5 sqrt(3)
  EXPECT_NEAR(s.chord_m(), chord, 1e-12);
  // Chord-relative distances are multiplied out; the multipliers are read from the text.
  const double grip_min = NumberAfter(text, "grip {", "min_distance { chords:");
  const double grip_act = NumberAfter(text, "grip {", "activation_distance { chords:");
  const double manip_min = NumberAfter(text, "manipulation {", "min_distance { chords:");
  const double manip_act = NumberAfter(text, "manipulation {", "activation_distance { chords:");
  EXPECT_DOUBLE_EQ(grip_min, 0.98);
  EXPECT_NEAR(s.grip.collision.params.min_distance_m, 0.98 * chord, 1e-12);
  EXPECT_NEAR(s.grip.collision.params.activation_distance_m, grip_act * chord, 1e-12);
  EXPECT_NEAR(s.manipulation.collision.params.min_distance_m, manip_min * chord, 1e-12);
  EXPECT_NEAR(s.manipulation.collision.params.activation_distance_m, manip_act * chord, 1e-12);
  // Absolute distances stay as written.
  EXPECT_DOUBLE_EQ(s.formation.collision.params.min_distance_m,
                   NumberAfter(text, "collision_avoidance {", "min_distance { meters:"));
  EXPECT_DOUBLE_EQ(s.formation.object.min_distance_m, NumberAfter(text, "object_avoidance {", "min_distance_m:"));
  // The object clearance takes the obstacle avoidance's gamma.
  EXPECT_DOUBLE_EQ(s.formation.object.gamma_per_m, s.formation.obstacle.params.gamma_per_m);
  EXPECT_DOUBLE_EQ(s.manipulation.permissible_radius_m, NumberAfter(text, "manipulation {", "permissible_radius_m:"));
  // The paper's obstacles.
  ASSERT_EQ(s.obstacles.size(), 3u);
  EXPECT_EQ(s.obstacles[1].name, "C2");
  EXPECT_EQ(s.obstacles[1].kind, ObstacleSpec::Kind::kCylinder);
  EXPECT_EQ(s.obstacles[1].cylinder.center, Eigen::Vector2d(20, 0));
  EXPECT_DOUBLE_EQ(s.obstacles[1].cylinder.radius_m, 3.0);
  EXPECT_EQ(s.parking.size(), 3u);
  EXPECT_NEAR(s.agent.p_stay, 1499.0 / 1500.0, 1e-15);
  EXPECT_DOUBLE_EQ(s.agent.fsm_alpha_threshold, 0.001);
  EXPECT_DOUBLE_EQ(s.object.radius_m, NumberAfter(text, "object {", "radius_m:"));
  EXPECT_DOUBLE_EQ(s.robot_start[2].x(), NumberAfter(LineStartingWith(text, "robot_start", 2), "{", "x:"));
  EXPECT_DOUBLE_EQ(s.hierarchy.damping, NumberAfter(text, "hierarchy {", "damping:"));
  // LoadScene reads the same.
  const Scene loaded = LoadScene(ConfigPath("paper_scene.textproto"));
  EXPECT_EQ(loaded.robots(), 3);
  EXPECT_NEAR(loaded.grip.collision.params.min_distance_m, 0.98 * chord, 1e-12);
}

TEST(Config, OtherShippedScenesParse) {
  for (const auto& entry : std::filesystem::directory_iterator(ConfigPath(""))) {
    if (entry.path().extension() != ".textproto") continue;
    EXPECT_NO_THROW(LoadScene(entry.path().string())) << entry.path();
  }
}

TEST(Config, UnknownField) {
  const std::string text = Replace(PaperText(), "mission {\n", "mission {\n  bogus_field: 3\n");
  ExpectError(text, LineOf(text, "bogus_field"), "bogus_field");
}


TEST(Config, SyntaxError) {
  // A missing ':' after a scalar field. The message is protobuf's tokenizer's ('Expected ":", found "120".'),
  // which does not repeat the field name; the file, line and column point at the offending token.
  const std::string text = Replace(PaperText(), "max_sim_time_s:", "max_sim_time_s");
  const size_t field = text.find("max_sim_time_s");
  const size_t line_start = text.rfind('\n', field) + 1;
  const size_t value = text.find_first_not_of(' ', field + std::string("max_sim_time_s").size());
  const std::string where = std::string(kName) + ":" + std::to_string(LineOf(text, "max_sim_time_s")) + ":" +
                            std::to_string(value - line_start + 1) + ":";
  const std::string message = ErrorOf(text);
  EXPECT_EQ(message.rfind(where, 0), 0u) << "expected '" << where << "' at the start of: " << message;
  // A value of the wrong type, reported at its line.
  const std::string bad_value = SetField(PaperText(), "mission {", "max_sim_time_s:", "abc");
  EXPECT_NE(ErrorOf(bad_value).find(std::string(kName) + ":" + std::to_string(LineOf(bad_value, "abc")) + ":"),
            std::string::npos)
      << ErrorOf(bad_value);
  // An unterminated message: reported in the file.
  const std::string paper = PaperText();
  const std::string unterminated = paper.substr(0, paper.rfind('}'));
  const std::string end_message = ErrorOf(unterminated);
  EXPECT_EQ(end_message.rfind(std::string(kName) + ":", 0), 0u) << end_message;
  // A field given twice is refused at its second line, by name.
  const size_t dt = paper.find("  dt_s:");
  const size_t after = paper.find('\n', dt) + 1;
  const std::string twice = paper.substr(0, after) + "  dt_s: 0.02\n" + paper.substr(after);
  ExpectError(twice, LineOf(twice, "dt_s: 0.02"), "dt_s");
}


TEST(Config, NegativeObstacleRadius) {
  const std::string text = SetField(PaperText(), "name: \"C2\"", "radius_m:", "-3");
  ExpectError(text, LineOf(text, "radius_m: -3"), "radius_m");
  EXPECT_NE(ErrorOf(text).find("C2"), std::string::npos) << ErrorOf(text);
}


TEST(Config, ZeroTimeStep) {
  const std::string text = SetField(PaperText(), "mission {", "dt_s:", "0");
  ExpectError(text, LineOf(text, "dt_s: 0 "), "dt_s");
}


TEST(Config, NegativeTimeStep) {
  const std::string text = SetField(PaperText(), "mission {", "dt_s:", "-0.01");
  ExpectError(text, LineOf(text, "dt_s: -0.01"), "dt_s");
}


TEST(Config, FewerThanThreeRobots) {
  const std::string paper = PaperText();
  std::string text = Replace(paper, LineStartingWith(paper, "robot_start", 2) + "\n", "");
  text = Replace(text, LineStartingWith(text, "parking", 2) + "\n", "");
  // Reported at the first robot_start.
  ExpectError(text, LineOf(text, "\nrobot_start") + 1, "robot_start");
  EXPECT_NE(ErrorOf(text).find("3"), std::string::npos);
}


TEST(Config, RobotStartsInsideObstacle) {
  // Robot 1 moved next to C2's centre (20, 0).
  const std::string paper = PaperText();
  const std::string text =
      Replace(paper, LineStartingWith(paper, "robot_start", 1), "robot_start { x: 20.5 y: 1.0 theta_rad: 0.0 }");
  ExpectError(text, LineOf(text, "x: 20.5"), "robot_start");
  EXPECT_NE(ErrorOf(text).find("C2"), std::string::npos) << ErrorOf(text);
}


TEST(Config, RobotsOverlap) {
  // Robot 2 moved 0.1 m from robot 1: closer than two radii.
  const std::string paper = PaperText();
  const std::string robot1 = LineStartingWith(paper, "robot_start", 1);
  const double x = NumberAfter(robot1, "{", "x:"), y = NumberAfter(robot1, "{", "y:");
  const std::string moved = "robot_start { x: " + std::to_string(x + 0.06) + " y: " + std::to_string(y + 0.08) +
                            " theta_rad: 0.0 }";
  const std::string text = Replace(paper, LineStartingWith(paper, "robot_start", 2), moved);
  ExpectError(text, LineOf(text, moved), "robot_start");
  EXPECT_NE(ErrorOf(text).find("overlapping robot 1"), std::string::npos) << ErrorOf(text);
}


TEST(Config, ObjectTooSmallToCage) {
  // Three robots of 0.2 m on 2.5 m cage radii in (1.965, 2.3).
  const std::string text = SetField(PaperText(), "object {", "radius_m:", "1.9");
  ExpectError(text, LineOf(text, "radius_m: 1.9"), "radius_m");
}


TEST(Config, ObjectTooLargeToCage) {
  const std::string text = SetField(PaperText(), "object {", "radius_m:", "2.35");
  ExpectError(text, LineOf(text, "radius_m: 2.35"), "radius_m");
}


TEST(Config, NanValue) {
  const std::string text = SetField(PaperText(), "robot {", "mass_kg:", "nan");
  ExpectError(text, LineOf(text, "mass_kg: nan"), "mass_kg");
  EXPECT_NE(ErrorOf(text).find("finite"), std::string::npos) << ErrorOf(text);
}


TEST(Config, ParkingCountMismatch) {
  const std::string paper = PaperText();
  const std::string text = Replace(paper, LineStartingWith(paper, "parking", 2) + "\n", "");
  // Reported at the first parking pose.
  ExpectError(text, LineOf(text, "\nparking") + 1, "parking");
}


TEST(Config, MissingSection) {
  // A missing section has no line of its own: config.h documents the message as "FILE: ...".
  const std::string paper = PaperText();
  const size_t begin = paper.find("hierarchy {");
  const size_t end = paper.find('}', begin);
  ASSERT_NE(begin, std::string::npos);
  const std::string text = paper.substr(0, begin) + paper.substr(end + 1);
  const std::string message = ErrorOf(text);
  EXPECT_EQ(message.rfind(std::string(kName) + ": ", 0), 0u) << message;
  EXPECT_NE(message.find("hierarchy"), std::string::npos) << message;
  // A nested one: the formation's circle gains.
  // (formation and grip have identical circle lines: remove the first, the formation's)
  const std::string circle = LineStartingWith(paper, "    circle {", 0) + "\n";
  const size_t at = paper.find(circle);
  ASSERT_NE(at, std::string::npos);
  const std::string nested = paper.substr(0, at) + paper.substr(at + circle.size());
  const std::string nested_message = ErrorOf(nested);
  EXPECT_NE(nested_message.find(kName), std::string::npos) << nested_message;
  EXPECT_NE(nested_message.find("circle"), std::string::npos) << nested_message;
  // It names the phase it is missing from.
  EXPECT_NE(nested_message.find("phases.formation"), std::string::npos) << nested_message;
  const std::string object_avoidance = LineStartingWith(paper, "    object_avoidance {", 0) + "\n";
  const size_t first = paper.find(object_avoidance);
  ASSERT_NE(first, std::string::npos);
  const std::string without = paper.substr(0, first) + paper.substr(first + object_avoidance.size());
  EXPECT_NE(ErrorOf(without).find("'object_avoidance' in phases.formation"), std::string::npos) << ErrorOf(without);
}

// --- Scenes that are valid field by field but cannot run to an end, or cannot succeed ---

TEST(Config, TimeStepLongerThanTheMission) {
  const std::string text = SetField(PaperText(), "mission {", "dt_s:", "500");
  ExpectError(text, LineOf(text, "dt_s: 500"), "must not exceed max_sim_time_s");
}

TEST(Config, MorePeriodsThanARunMayHave) {
  // A tiny step never finishes (it would write tens of MB a second until the disk fills); so does a huge time.
  const std::string tiny = SetField(PaperText(), "mission {", "dt_s:", "1e-9");
  ExpectError(tiny, LineOf(tiny, "max_sim_time_s:"), "control periods");
  const std::string tinier = SetField(PaperText(), "mission {", "dt_s:", "1e-300");
  EXPECT_NE(ErrorOf(tinier).find("control periods"), std::string::npos) << ErrorOf(tinier);
  const std::string forever = SetField(PaperText(), "mission {", "max_sim_time_s:", "1e308");
  ExpectError(forever, LineOf(forever, "max_sim_time_s: 1e308"), "more control periods than a number holds");
  const std::string long_run = SetField(PaperText(), "mission {", "max_sim_time_s:", "1e5");
  ExpectError(long_run, LineOf(long_run, "max_sim_time_s: 1e5"), "asks for 1e+07 control periods");
}

std::string WithRobots(int n) {
  // n robots in a column (2 m apart, clear of the obstacles), parking poses likewise, the object caged by them.
  std::string text = PaperText();
  for (int k = 2; k >= 0; --k) text = Replace(text, LineStartingWith(text, "robot_start", k) + "\n", "");
  for (int k = 2; k >= 0; --k) text = Replace(text, LineStartingWith(text, "parking", k) + "\n", "");
  for (int i = 0; i < n; ++i) {
    text += "robot_start { x: " + std::to_string(-10.0 - 2.0 * (i % 10)) + " y: " + std::to_string(2.0 * (i / 10)) +
            " theta_rad: 0 }\n";
    text += "parking { x: " + std::to_string(40.0 + 2.0 * (i % 10)) + " y: " + std::to_string(2.0 * (i / 10)) +
            " theta_rad: 0 }\n";
  }
  return text;
}

TEST(Config, MoreRobotsThanTheLimit) {
  const std::string text = WithRobots(kMaxSceneRobots + 1);
  const std::string message = ErrorOf(text);
  EXPECT_NE(message.find("at most " + std::to_string(kMaxSceneRobots) + " robots"), std::string::npos) << message;
  EXPECT_NE(message.find("has " + std::to_string(kMaxSceneRobots + 1)), std::string::npos) << message;
}

TEST(Config, RobotsThatDoNotFitOnTheFormationCircle) {
  // 40 robots of 0.2 m on the 2.5 m circle: neighbours 0.39 m apart, closer than two radii.
  const std::string text = WithRobots(40);
  ExpectError(text, LineOf(text, "body_radius_m:"), "40 robots of radius 0.2 m do not fit side by side");
  // A huge body is reported at its own line, with numbers a person can read.
  const std::string huge = SetField(PaperText(), "robot {", "body_radius_m:", "1e308");
  ExpectError(huge, LineOf(huge, "body_radius_m: 1e308"), "radius 1e+308 m do not fit");
}

TEST(Config, RobotStartingWithinTheObstacleAvoidanceDistance) {
  // C2 is a cylinder of 3 m at (20, 0); the formation's avoidance distance is 0.3 m: 0.25 m from its surface.
  const std::string paper = PaperText();
  const std::string text =
      Replace(paper, LineStartingWith(paper, "robot_start", 1), "robot_start { x: 23.25 y: 0.0 theta_rad: 0.0 }");
  ExpectError(text, LineOf(text, "x: 23.25"), "obstacle avoidance distance (0.3 m) of obstacle 'C2'");
}

TEST(Config, ParkingPosesTooCloseToEachOther) {
  const std::string paper = PaperText();
  const std::string first = LineStartingWith(paper, "parking", 0);
  // Parking pose 1 on parking pose 0.
  const std::string text = Replace(paper, LineStartingWith(paper, "parking", 1), first);
  const std::string message = ErrorOf(text);
  EXPECT_NE(message.find("parking pose 1 is 0 m from parking pose 0"), std::string::npos) << message;
  EXPECT_NE(message.find("collision avoidance distance"), std::string::npos) << message;
}

TEST(Config, ANameThatWouldBreakTheOutputs) {
  const std::string tab = Replace(PaperText(), "name: \"paper_scene\"", "name: \"tab\\there\"");
  ExpectError(tab, LineOf(tab, "name: \"tab"), "control character (byte 9");
  const std::string bad_utf8 = Replace(PaperText(), "name: \"paper_scene\"", "name: \"bad\\377name\"");
  ExpectError(bad_utf8, LineOf(bad_utf8, "name: \"bad"), "not valid UTF-8");
  const std::string accents = Replace(PaperText(), "name: \"paper_scene\"", "name: \"sc\xc3\xa8ne\"");
  EXPECT_NO_THROW(ParseScene(accents, kName));
}

TEST(Config, AByteOrderMarkIsNamed) {
  const std::string message = ErrorOf("\xEF\xBB\xBF" + PaperText());
  EXPECT_EQ(message.rfind(std::string(kName) + ":1:1: ", 0), 0u) << message;
  EXPECT_NE(message.find("byte-order mark"), std::string::npos) << message;
}

TEST(Config, MissingFile) {
  const std::string path = ConfigPath("does_not_exist.textproto");
  try {
    LoadScene(path);
    ADD_FAILURE() << "accepted a missing file";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace caging
