// Unit tests of the Robotino model (robot_model.h) against paper-math.md section 1, computed independently here.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>
#include <stdexcept>

#include "caging/model/robot_model.h"

namespace caging {
namespace {

const double kSqrt3 = std::sqrt(3.0);

// The wheel matrix written out from the note: row j = [d_jx, d_jy, b] / r_w.
Eigen::Matrix3d NoteWheelMatrix(double b, double r_w) {
  Eigen::Matrix3d E;
  E << -kSqrt3 / 2, 0.5, b,  //
      0.0, -1.0, b,          //
      kSqrt3 / 2, 0.5, b;
  return E / r_w;
}

// The closed-form inverse of the note: r_w [[-sqrt3/3, 0, sqrt3/3], [1/3, -2/3, 1/3], [1/(3b), 1/(3b), 1/(3b)]].
Eigen::Matrix3d NoteWheelMatrixInverse(double b, double r_w) {
  Eigen::Matrix3d Einv;
  Einv << -kSqrt3 / 3, 0.0, kSqrt3 / 3,  //
      1.0 / 3, -2.0 / 3, 1.0 / 3,        //
      1.0 / (3 * b), 1.0 / (3 * b), 1.0 / (3 * b);
  return r_w * Einv;
}

// Not the paper's numbers, so that a test cannot pass by coincidence of the defaults.
RobotParams OddParams() {
  RobotParams p;
  p.mass_kg = 1.7;
  p.body_inertia_kgm2 = 0.021;
  p.wheel_inertia_kgm2 = 0.004;
  p.body_radius_m = 0.23;
  p.wheel_distance_m = 0.151;
  p.wheel_radius_m = 0.035;
  p.max_wheel_torque_nm = 0.9;
  return p;
}

double MaxAbs(const Eigen::MatrixXd& m) { return m.cwiseAbs().maxCoeff(); }

// The world-frame form Mbar qddot = R(theta) tau_B as a first-order system of [q; qdot], with a body wrench that
// varies in time so that every term of the body form is exercised.
Eigen::Vector3d BodyWrenchAt(double t) {
  return Eigen::Vector3d(0.8 * std::sin(1.3 * t) + 0.3, -0.5 * std::cos(0.7 * t), 0.05 * std::sin(2.1 * t) + 0.02);
}

Eigen::Matrix<double, 6, 1> WorldRate(const RobotinoModel& model, double t, const Eigen::Matrix<double, 6, 1>& x) {
  Eigen::Matrix<double, 6, 1> dx;
  dx.head<3>() = x.tail<3>();
  dx.tail<3>() = (Rotation(x(2)) * BodyWrenchAt(t)).cwiseQuotient(model.inertia());
  return dx;
}

Eigen::Matrix<double, 6, 1> Rk4Step(const RobotinoModel& model, double t, const Eigen::Matrix<double, 6, 1>& x,
                                    double h) {
  const auto k1 = WorldRate(model, t, x);
  const auto k2 = WorldRate(model, t + h / 2, x + h / 2 * k1);
  const auto k3 = WorldRate(model, t + h / 2, x + h / 2 * k2);
  const auto k4 = WorldRate(model, t + h, x + h * k3);
  return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
}

Eigen::Vector3d BodyTwist(const Eigen::Matrix<double, 6, 1>& x) {
  return Rotation(x(2)).transpose() * x.tail<3>();
}

TEST(RobotModel, WheelMatrixMatchesNote) {
  const RobotParams p = OddParams();
  const RobotinoModel model(p);
  EXPECT_LT(MaxAbs(model.wheel_matrix() - NoteWheelMatrix(p.wheel_distance_m, p.wheel_radius_m)), 1e-12);
}

TEST(RobotModel, WheelMatrixInverseIsInverseAndMatchesClosedForm) {
  for (const RobotParams& p : {RobotParams{}, OddParams()}) {
    const RobotinoModel model(p);
    const Eigen::Matrix3d& E = model.wheel_matrix();
    const Eigen::Matrix3d& Einv = model.wheel_matrix_inverse();
    EXPECT_LT(MaxAbs(Einv * E - Eigen::Matrix3d::Identity()), 1e-12);
    EXPECT_LT(MaxAbs(E * Einv - Eigen::Matrix3d::Identity()), 1e-12);
    EXPECT_LT(MaxAbs(Einv - NoteWheelMatrixInverse(p.wheel_distance_m, p.wheel_radius_m)), 1e-12);
    // The closed form is also an inverse of the note's E (checks the note, independently of the model).
    EXPECT_LT(MaxAbs(NoteWheelMatrixInverse(p.wheel_distance_m, p.wheel_radius_m) *
                         NoteWheelMatrix(p.wheel_distance_m, p.wheel_radius_m) -
                     Eigen::Matrix3d::Identity()),
              1e-12);
  }
}

TEST(RobotModel, InertiaIsDiagonalPlusWheelsAndIsotropic) {
  for (const RobotParams& p : {RobotParams{}, OddParams()}) {
    const RobotinoModel model(p);
    const Eigen::Matrix3d E = NoteWheelMatrix(p.wheel_distance_m, p.wheel_radius_m);
    const Eigen::Matrix3d EtE = E.transpose() * E;
    const Eigen::Vector3d expected =
        Eigen::Vector3d(p.mass_kg, p.mass_kg, p.body_inertia_kgm2) + p.wheel_inertia_kgm2 * EtE.diagonal();
    EXPECT_LT((model.inertia() - expected).cwiseAbs().maxCoeff(), 1e-12);
    // The note's closed form (I_phi / r_w^2) diag(3/2, 3/2, 3 b^2), and E^T E really is diagonal.
    const double k = p.wheel_inertia_kgm2 / (p.wheel_radius_m * p.wheel_radius_m);
    EXPECT_NEAR(model.inertia()(0), p.mass_kg + 1.5 * k, 1e-10);
    EXPECT_NEAR(model.inertia()(2), p.body_inertia_kgm2 + 3 * k * p.wheel_distance_m * p.wheel_distance_m, 1e-10);
    EXPECT_LT(std::abs(EtE(0, 1)) + std::abs(EtE(0, 2)) + std::abs(EtE(1, 2)), 1e-9 * EtE.norm());
    EXPECT_NEAR(model.inertia()(0), model.inertia()(1), 1e-12 * model.inertia()(0));
  }
}

TEST(RobotModel, WheelTorqueWrenchRoundTrip) {
  const RobotinoModel model(OddParams());
  std::mt19937 rng(11);
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Vector3d tau_B(normal(rng), normal(rng), 0.1 * normal(rng));
    const Eigen::Vector3d tau_phi = model.WheelTorquesFromWrench(tau_B);
    EXPECT_LT((model.WrenchFromWheelTorques(tau_phi) - tau_B).norm(), 1e-12 * (1 + tau_B.norm()));
    // tau_B = E^T tau_phi with the note's E, computed here.
    const Eigen::Matrix3d E = NoteWheelMatrix(OddParams().wheel_distance_m, OddParams().wheel_radius_m);
    EXPECT_LT((E.transpose() * tau_phi - tau_B).norm(), 1e-12 * (1 + tau_B.norm()));
    const Eigen::Vector3d back = model.WheelTorquesFromWrench(model.WrenchFromWheelTorques(tau_phi));
    EXPECT_LT((back - tau_phi).norm(), 1e-12 * (1 + tau_phi.norm()));
  }
}

TEST(RobotModel, PowerBalance) {
  // The wheels' power tau_phi . phidot equals the body's tau_B . eta when phidot = E eta and tau_B = E^T tau_phi.
  const RobotinoModel model(OddParams());
  std::mt19937 rng(12);
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Vector3d tau_phi(normal(rng), normal(rng), normal(rng));
    const Eigen::Vector3d eta(normal(rng), normal(rng), 3 * normal(rng));
    const Eigen::Vector3d phidot = model.wheel_matrix() * eta;
    const double wheel_power = tau_phi.dot(phidot);
    const double body_power = model.WrenchFromWheelTorques(tau_phi).dot(eta);
    EXPECT_NEAR(wheel_power, body_power, 1e-10 * (1 + std::abs(wheel_power)));
  }
}

TEST(RobotModel, ClipWheelTorquesPerWheel) {
  const RobotinoModel model(OddParams());  // limit 0.9
  const Eigen::Vector3d clipped = model.ClipWheelTorques(Eigen::Vector3d(2.0, -0.5, -3.0));
  EXPECT_DOUBLE_EQ(clipped(0), 0.9);
  EXPECT_DOUBLE_EQ(clipped(1), -0.5);  // within the limit: untouched, unlike a uniform scaling
  EXPECT_DOUBLE_EQ(clipped(2), -0.9);
  const Eigen::Vector3d inside(0.3, -0.89, 0.0);
  EXPECT_EQ(model.ClipWheelTorques(inside), inside);
}

TEST(RobotModel, ScaleWheelTorquesKeepsDirection) {
  const RobotinoModel model(OddParams());
  const double limit = OddParams().max_wheel_torque_nm;
  std::mt19937 rng(13);
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Vector3d tau(3 * normal(rng), 3 * normal(rng), 3 * normal(rng));
    const Eigen::Vector3d scaled = model.ScaleWheelTorques(tau);
    if (tau.cwiseAbs().maxCoeff() > limit) {
      EXPECT_NEAR(scaled.cwiseAbs().maxCoeff(), limit, 1e-12);
      // Parallel and in the same sense: the cosine of the angle is 1.
      EXPECT_NEAR(scaled.dot(tau) / (scaled.norm() * tau.norm()), 1.0, 1e-12);
      // Hence the body wrench keeps its direction too.
      const Eigen::Vector3d w = model.WrenchFromWheelTorques(tau), ws = model.WrenchFromWheelTorques(scaled);
      EXPECT_NEAR(ws.dot(w) / (ws.norm() * w.norm()), 1.0, 1e-12);
    } else {
      EXPECT_EQ(scaled, tau);
    }
  }
}

TEST(RobotModel, BodyFormAgreesWithWorldForm) {
  // Integrate the world form accurately, read eta = R(theta)^T qdot along the way, differentiate it by central
  // differences and compare with the body form's etadot = Mbar^{-1}(tau_B - S(omega) Mbar eta).
  const RobotinoModel model(OddParams());
  Eigen::Matrix<double, 6, 1> x;
  x << 0.4, -1.2, 0.3, 0.7, -0.4, 2.5;  // spinning: the S(omega) term matters
  const double dt = 1e-3, h = 1e-4;
  double t = 0;
  double worst = 0;
  for (int k = 0; k < 2000; ++k) {
    if (k % 100 == 0) {
      const Eigen::Vector3d eta_plus = BodyTwist(Rk4Step(model, t, x, h));
      const Eigen::Vector3d eta_minus = BodyTwist(Rk4Step(model, t, x, -h));
      const Eigen::Vector3d etadot_fd = (eta_plus - eta_minus) / (2 * h);
      const Eigen::Vector3d etadot = model.BodyAcceleration(BodyTwist(x), BodyWrenchAt(t));
      worst = std::max(worst, (etadot - etadot_fd).cwiseAbs().maxCoeff());
      // Not trivially zero: the rotation term is large compared with the tolerance.
      EXPECT_GT(etadot.norm(), 0.1);
    }
    x = Rk4Step(model, t, x, dt);
    t += dt;
  }
  EXPECT_LT(worst, 1e-6);
}

TEST(RobotModel, BodyAccelerationHandComputed) {
  const RobotinoModel model(OddParams());
  const Eigen::Vector3d eta(0.5, -0.25, 2.0), tau(1.0, 0.5, 0.1);
  const Eigen::Vector3d m = model.inertia();
  // S(omega) eta = [-omega v, omega u, 0] = [0.5, 1.0, 0].
  const Eigen::Vector3d expected(tau(0) / m(0) - 0.5, tau(1) / m(1) - 1.0, tau(2) / m(2));
  EXPECT_LT((model.BodyAcceleration(eta, tau) - expected).norm(), 1e-12);
}

TEST(RobotModel, KineticEnergy) {
  const RobotinoModel model(OddParams());
  const Eigen::Vector3d qdot(0.3, -0.7, 1.9);
  const Eigen::Vector3d m = model.inertia();
  EXPECT_NEAR(model.KineticEnergy(qdot),
              0.5 * (m(0) * 0.09 + m(1) * 0.49 + m(2) * 1.9 * 1.9), 1e-12);
}

TEST(RobotModel, WrapAngleRange) {
  EXPECT_DOUBLE_EQ(WrapAngle(M_PI), M_PI);
  EXPECT_DOUBLE_EQ(WrapAngle(-M_PI), M_PI);  // -pi is outside (-pi, pi]
  EXPECT_DOUBLE_EQ(WrapAngle(0.0), 0.0);
  EXPECT_NEAR(WrapAngle(M_PI + 1e-9), -M_PI + 1e-9, 1e-15);
  EXPECT_NEAR(WrapAngle(-M_PI - 1e-9), M_PI - 1e-9, 1e-15);
  EXPECT_NEAR(WrapAngle(2 * M_PI + 0.5), 0.5, 1e-14);
  EXPECT_NEAR(WrapAngle(-7.0), -7.0 + 2 * M_PI, 1e-14);
  std::mt19937 rng(14);
  std::uniform_real_distribution<double> angle(-50, 50);
  for (int trial = 0; trial < 1000; ++trial) {
    const double a = angle(rng);
    const double w = WrapAngle(a);
    EXPECT_GT(w, -M_PI);
    EXPECT_LE(w, M_PI);
    // Differs from a by a whole number of turns.
    const double turns = (a - w) / (2 * M_PI);
    EXPECT_NEAR(turns, std::round(turns), 1e-12);
  }
}

TEST(RobotModel, RotationIsOrthonormal) {
  for (double theta : {-3.0, -1.0, 0.0, 0.4, 2.0, 7.5}) {
    const Eigen::Matrix3d R = Rotation(theta);
    EXPECT_LT(MaxAbs(R.transpose() * R - Eigen::Matrix3d::Identity()), 1e-14);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-14);
    EXPECT_NEAR(R(0, 0), std::cos(theta), 1e-15);
    EXPECT_NEAR(R(1, 0), std::sin(theta), 1e-15);  // body x axis in the world: (cos, sin)
    EXPECT_DOUBLE_EQ(R(2, 2), 1.0);
    EXPECT_LT(MaxAbs(Rotation(theta) * Rotation(0.3) - Rotation(theta + 0.3)), 1e-14);
  }
}

TEST(RobotModel, ConstructorRejectsNonPositiveParameters) {
  auto with = [](auto setter) {
    RobotParams p;
    setter(p);
    return p;
  };
  EXPECT_NO_THROW(RobotinoModel{RobotParams{}});
  for (double bad : {0.0, -1.0, std::nan("")}) {
    EXPECT_THROW(RobotinoModel{with([&](RobotParams& p) { p.mass_kg = bad; })}, std::invalid_argument);
    EXPECT_THROW(RobotinoModel{with([&](RobotParams& p) { p.body_inertia_kgm2 = bad; })}, std::invalid_argument);
    EXPECT_THROW(RobotinoModel{with([&](RobotParams& p) { p.body_radius_m = bad; })}, std::invalid_argument);
    EXPECT_THROW(RobotinoModel{with([&](RobotParams& p) { p.wheel_distance_m = bad; })}, std::invalid_argument);
    EXPECT_THROW(RobotinoModel{with([&](RobotParams& p) { p.wheel_radius_m = bad; })}, std::invalid_argument);
    EXPECT_THROW(RobotinoModel{with([&](RobotParams& p) { p.max_wheel_torque_nm = bad; })}, std::invalid_argument);
  }
  // Massless wheels are a valid (idealised) model; negative wheel inertia is not.
  EXPECT_NO_THROW(RobotinoModel{with([](RobotParams& p) { p.wheel_inertia_kgm2 = 0; })});
  EXPECT_THROW(RobotinoModel{with([](RobotParams& p) { p.wheel_inertia_kgm2 = -0.01; })}, std::invalid_argument);
}

}  // namespace
}  // namespace caging
