// Measurement faults: what the deciding part sees of the team when the robots' state samples are lost, stale or
// wrong. A MeasurementChannel sits between the true team state and MissionControl::Control; the plant and the
// recorder keep the true state. Only the team state (poses and velocities) is faulted: the obstacle proximities,
// the contact forces and the object are the environment's own measurements and stay true.
//
// Three models (docs/experiment.md gives them in full), each active on the window t0 <= t < t1 for one robot or
// all of them, and spelt in the one fault grammar (fault_spec.h) as KIND:robot-K@t0+(t1 - t0)[=p], robots for all:
//   drop      each robot's sample is lost with probability p, independently per robot and period; the deciding
//             part uses the last sample it received (hold-last-value: pose and velocity of that period).
//             The paper's "loss of partial state information" (its Section 8.6) is this model for one robot.
//   stale     the robot's sample is stuck at its value at the first period of the window (pose and velocity).
//   spurious  with probability p per robot and period the measured pose is offset by independent Gaussian errors
//             of standard deviations sigma_xy (on x and on y) and sigma_theta; the velocity is true.
// Outside every window the measurement is the true state; a channel without faults returns the truth itself and
// draws nothing.
//
// Randomness: one std::mt19937_64 seeded explicitly; uniforms from its top 53 bits and Gaussians by Box-Muller
// (not the <random> distributions, whose algorithms differ between standard libraries). Observe() draws a fixed
// number of numbers per faulted robot and period whether or not a sample is dropped, so the draws of one fault do
// not shift with another's outcomes. The same seed and the same true states give the same measurements.
// Real-time safe: Observe() does not allocate (the buffers are sized at construction).
#pragma once

#include <cstdint>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "caging/mission/fault_spec.h"
#include "caging/model/random.h"
#include "caging/model/team_state.h"

namespace caging {

enum class FaultKind { kDrop, kStale, kSpurious };
const char* FaultKindName(FaultKind kind);

struct MeasurementFault {
  FaultKind kind = FaultKind::kDrop;
  int robot = -1;             // the robot faulted; -1: every robot
  double t0_s = 0, t1_s = 0;  // active on t0 <= t < t1
  double probability = 1;     // drop, spurious: per robot and period
  double sigma_xy_m = 0;      // spurious: standard deviation on x and on y
  double sigma_theta_rad = 0; // spurious: on the heading
};

// The measurement fault a spec of the fault grammar names: drop, stale or spurious, of robot-K or robots, on the
// window @T+DURATION (both required). Throws FaultSpecError naming the spec.
MeasurementFault MeasurementFaultOf(const FaultSpec& spec);
MeasurementFault ParseMeasurementFault(const std::string& text);
// The spec ParseMeasurementFault reads back to the same fault.
std::string FaultSpecString(const MeasurementFault& fault);
// Checks a fault against a team of `robots`: its robot index exists, 0 <= t0 < t1, p in [0, 1] (a spec's p is in
// (0, 1]: ParseFaultSpec), sigmas finite and >= 0.
void ValidateFault(const MeasurementFault& fault, int robots);

class MeasurementChannel {
 public:
  // No faults: Observe returns the truth. Throws FaultSpecError for a fault ValidateFault rejects.
  MeasurementChannel() = default;
  MeasurementChannel(int robots, std::vector<MeasurementFault> faults, std::uint64_t seed);

  bool has_faults() const { return !faults_.empty(); }
  const std::vector<MeasurementFault>& faults() const { return faults_; }

  // The measurement of period `step` (time t at its start) of the true state. Calling it again with the same
  // step returns the same measurement without drawing (the one-process mission asks for a period's state both
  // when it closes a period and when it starts the next). Steps must not go backwards.
  const TeamState& Observe(long step, double t, const TeamState& truth);

  // Per robot: true if its measurement in the last Observe differed from the truth by a fault (for logs, tests).
  bool faulted(int robot) const { return faulted_[robot] != 0; }

 private:
  double Uniform();  // [0, 1)
  double Gaussian();

  std::vector<MeasurementFault> faults_;
  std::mt19937_64 rng_;
  TeamState observed_;
  TeamState held_;                  // the last sample received from each robot (drop)
  TeamState frozen_;                // the value each stale fault holds, per robot
  std::vector<char> frozen_taken_;  // per fault: its stale value has been captured
  std::vector<char> faulted_;
  long last_step_ = -1;
};

// Notices a measurement stuck at an old value, as a stuck sensor that keeps sending gives it: a robot whose measured
// pose is exactly that of the period before while its measured velocity says it moved (by more than 1e-9 m or rad
// over the period). Fresh samples of a moving robot always differ, since the plant integrates them; a robot at
// rest repeats its pose with zero velocity and is rightly not flagged (its old value is still true). A dropped
// sample held at its last value (drop) is flagged too: it is as old.
class StuckMeasurementCheck {
 public:
  explicit StuckMeasurementCheck(int robots) : previous_(robots), stuck_(robots, 0) {}
  // Once per period, with that period's measurement.
  void Observe(const TeamState& measured, double dt_s);
  bool stuck(int robot) const { return stuck_[robot] != 0; }
  // A period no measurement was used in (held): nothing is stuck, and the next period has nothing to compare with.
  void Forget();

 private:
  TeamState previous_;
  bool have_previous_ = false;
  std::vector<char> stuck_;
};

}  // namespace caging
