// The control law against the analytic solution of its linear error system, and the joint
// velocity step against the limits it must keep.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "rhecs/domain/control.hpp"
#include "rhecs/domain/stereo_rig.hpp"

using namespace rhecs;

namespace {

/// The loop on an ideal plant (the tip moves exactly as commanded, g linear with Jacobian J):
/// returns the tip's distance from the target after `t_s`, recording the worst deviation from
/// `expected(t)` on the way.
template <class Expected>
double runLoop(const Eigen::Matrix<double, 4, 3>& J, const Eigen::Matrix<double, 4, 3>& J_nominal, const ServoGains& gains,
               const Eigen::Vector3d& start, double t_s, double dt_s, Expected&& expected, double* worst_deviation) {
  VisualServoLaw law(gains);
  Eigen::Vector3d r = start;  // the target is the origin
  *worst_deviation = 0;
  for (double t = 0; t < t_s; t += dt_s) {
    *worst_deviation = std::max(*worst_deviation, (r - expected(t)).norm());
    r += law.step(J * r, J_nominal, dt_s) * dt_s;
  }
  return r.norm();
}

Eigen::Matrix<double, 4, 3> rigJacobian() { return DefaultRig::rig().jacobian(DefaultRig::workspaceCentre()); }

}  // namespace

TEST(VisualServo, WithTheExactJacobianTheErrorFollowsTheSecondOrderSystem) {
  // s² + k_p s + k_i with k_p = 12, k_i = 36: a double pole at −6, so from rest-free start x0
  // (ẋ(0) = −k_p x0) the error is x(t) = x0 (1 − 6t) e^{−6t}. Euler at dt = 1e-4 s is within
  // 1e-3 of that (its error is O(dt·k_p)).
  ServoGains g;
  g.max_speed_m_s = 10;  // not limited here
  g.max_integral_m_times_s = 10;
  const Eigen::Vector3d x0(0.004, -0.003, 0.002);
  double worst;
  const double final_m = runLoop(rigJacobian(), rigJacobian(), g, x0, 3.0, 1e-4,
                                 [&](double t) -> Eigen::Vector3d { return x0 * (1 - 6 * t) * std::exp(-6 * t); }, &worst);
  EXPECT_LT(worst, 1e-3 * x0.norm());
  EXPECT_LT(final_m, 1e-6);
}

TEST(VisualServo, AWrongJacobianChangesTheTransientNotTheRestingPoint) {
  // Ĵ off by 20 % in every entry (a far worse calibration than `large`): the loop still comes to
  // rest on the target, to 1 µm after 8 s at the frame rate (dt = 1/60 s).
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  const Eigen::Matrix<double, 4, 3> J = rigJacobian();
  ServoGains g;
  g.max_speed_m_s = 10;
  g.max_integral_m_times_s = 10;
  for (int trial = 0; trial < 10; ++trial) {
    Eigen::Matrix<double, 4, 3> Jn = J;
    for (int i = 0; i < 4; ++i)
      for (int k = 0; k < 3; ++k) Jn(i, k) *= 1 + u(rng);
    double ignored;
    const double final_m = runLoop(J, Jn, g, Eigen::Vector3d(0.01, 0.02, -0.01), 8.0, 1.0 / 60, [](double) {
      return Eigen::Vector3d::Zero().eval();
    }, &ignored);
    EXPECT_LT(final_m, 1e-6) << "trial " << trial;
  }
}

TEST(VisualServo, TheIntegralRemovesASteadyDisturbance) {
  // The plant drifts at 2 mm/s (a joint offset the Jacobian does not know): proportional control
  // alone rests off target; with the integral the error vanishes.
  const Eigen::Matrix<double, 4, 3> J = rigJacobian();
  const Eigen::Vector3d drift(0.002, 0, -0.001);
  for (const double k_i : {0.0, 36.0}) {
    ServoGains g;
    g.k_i_per_s2 = k_i;
    VisualServoLaw law(g);
    Eigen::Vector3d r(0.01, 0, 0);
    const double dt = 1.0 / 60;
    for (int k = 0; k < 600; ++k) r += (law.step(J * r, J, dt) + drift) * dt;
    if (k_i == 0) EXPECT_NEAR(r.norm(), drift.norm() / g.k_p_per_s, 2e-5);  // rests where k_p x = drift
    else EXPECT_LT(r.norm(), 1e-6);
  }
}

TEST(VisualServo, TheSpeedLimitHoldsAndTheIntegralDoesNotWindUp) {
  // From 10 cm away at 5 cm/s: every command within the limit, and no overshoot beyond 1 mm at
  // the end of the approach (an integral that grew during the 2 s at the limit would carry the
  // tip centimetres past). Twice: with the integral's bound, and with conditional integration
  // alone (the bound out of the way).
  const Eigen::Matrix<double, 4, 3> J = rigJacobian();
  for (const double bound : {ServoGains{}.max_integral_m_times_s, 10.0}) {
  ServoGains g;
  g.max_integral_m_times_s = bound;
  VisualServoLaw law(g);
  Eigen::Vector3d r(0.1, 0, 0);
  const double dt = 1.0 / 60;
  double closest_x = r.x();
  for (int k = 0; k < 600; ++k) {
    const Eigen::Vector3d v = law.step(J * r, J, dt);
    ASSERT_LE(v.norm(), g.max_speed_m_s * (1 + 1e-12)) << "step " << k;
    r += v * dt;
    closest_x = std::min(closest_x, r.x());
  }
  EXPECT_GT(closest_x, -0.001) << bound;
  EXPECT_LT(r.norm(), 1e-6) << bound;
  }
}

TEST(JointVelocity, MovesTheTipAsAskedWithinTheLimits) {
  // Random joints and tip velocities: never over a joint's speed limit, never past its position
  // limit within the period; where neither binds and the finger is not near a singularity, the
  // tip velocity is the one asked for, to rounding.
  const FingerKinematics finger;
  const JointLimits& lim = finger.limits();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0, 1), s(-1, 1);
  const double dt = 1.0 / 60;
  int free_cases = 0;
  for (int i = 0; i < 2000; ++i) {
    Eigen::Vector3d q;
    for (int j = 0; j < 3; ++j) q[j] = lim.min_rad[j] + u(rng) * (lim.max_rad[j] - lim.min_rad[j]);
    const Eigen::Vector3d v = 0.3 * Eigen::Vector3d(s(rng), s(rng), s(rng));  // up to 0.5 m/s: the limits bind often
    const Eigen::Vector3d qdot = jointVelocityFor(finger, q, v, dt);
    for (int j = 0; j < 3; ++j) {
      ASSERT_LE(std::abs(qdot[j]), lim.max_speed_rad_s[j] * (1 + 1e-12)) << i;
      ASSERT_TRUE(lim.contains(q + qdot * dt, 1e-12)) << i;
    }
    const Eigen::Matrix3d J = finger.jacobian(q);
    const Eigen::Vector3d exact = J.inverse() * v;
    const Eigen::Vector3d sigma = Eigen::JacobiSVD<Eigen::Matrix3d>(J).singularValues();
    const bool free = sigma[2] > 0.005 && (exact.array().abs() < lim.max_speed_rad_s.array()).all() &&
                      lim.contains(q + exact * dt);
    if (free) {
      ++free_cases;
      EXPECT_LT((J * qdot - v).norm(), 1e-9 * v.norm()) << i;
    }
  }
  EXPECT_GT(free_cases, 100);
}

TEST(JointVelocity, KeepsTheDirectionUnderTheSpeedLimitAndNeverPushesPastALimit) {
  const FingerKinematics finger;
  const JointLimits& lim = finger.limits();
  const double dt = 1.0 / 60;
  // Fast enough that the speed limit binds, from a pose well inside the limits: scaled, not bent.
  const Eigen::Vector3d q(0.1, 0.5, -0.9), v(2.0, -1.0, 1.5);
  const Eigen::Vector3d exact = finger.jacobian(q).inverse() * v, qdot = jointVelocityFor(finger, q, v, dt);
  ASSERT_GT((exact.array().abs() / lim.max_speed_rad_s.array()).maxCoeff(), 1.0);  // it does bind
  EXPECT_NEAR(qdot.normalized().dot(exact.normalized()), 1.0, 1e-12);
  EXPECT_NEAR((qdot.array().abs() / lim.max_speed_rad_s.array()).maxCoeff(), 1.0, 1e-12);
  // A joint at (or, by encoder noise, just past) its limit is never driven further out.
  for (const double past : {0.0, 1e-3})
    for (int j = 0; j < 3; ++j)
      for (const int side : {-1, 1}) {
        Eigen::Vector3d at = q;
        at[j] = (side > 0 ? lim.max_rad[j] : lim.min_rad[j]) + side * past;
        const Eigen::Matrix3d J = finger.jacobian(at);
        const Eigen::Vector3d outwards = J.col(j) * side * 0.05;  // the tip motion that joint j alone would make outwards
        const Eigen::Vector3d u = jointVelocityFor(finger, at, outwards, dt);
        EXPECT_LE(side * u[j], 1e-12) << "joint " << j << " side " << side << " past " << past;
      }
}
