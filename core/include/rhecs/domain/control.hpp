#pragma once
// The paper's visual-servo law (paper §9; domain/README.md §5.3, §5.4) and the step from a tip
// velocity to safe joint velocities (domain/README.md §5.5). Pure: no I/O, no clock; the control
// stages are thin adapters over these.
//
// With r the tip, r* the target, g the map to the four image coordinates and e = g(r) − g(r*):
//   ṙ = −(k_p Ĵ⁺e + k_i z),   ż = Ĵ⁺e,
// Ĵ⁺ = (ĴᵀĴ)⁻¹Ĵᵀ the pseudo-inverse of the nominal 4×3 image Jacobian. Integrating Ĵ⁺e rather
// than e keeps the image noise the hand cannot act on (the epipolar component) out of the
// integrator. With Ĵ = J the error obeys s² + k_p s + k_i = 0; an error in Ĵ changes the
// transient, not where the loop comes to rest, which is e = 0 — for a target that is the image
// pair of some point. A target made through a model (an offset from what was seen) may not be:
// then the loop rests where Ĵᵀe = 0, which Ĵ does move.
#include <Eigen/Core>

#include "rhecs/domain/finger_kinematics.hpp"

namespace rhecs {

struct ServoGains {
  double k_p_per_s = 12.0;         ///< proportional gain
  double k_i_per_s2 = 36.0;        ///< integral gain (k_p = 12, k_i = 36: a double pole at −6 /s)
  double max_speed_m_s = 0.05;     ///< the tip's speed limit
  double max_integral_m_times_s = 0.0005;  ///< anti-windup: |z| (m·s) never exceeds this; k_i times it is 1.8 cm/s
};

class VisualServoLaw {
 public:
  explicit VisualServoLaw(const ServoGains& gains = {}) : gains_(gains) {}

  /// One control period of `dt_s`: the image error (px; u1 v1 u2 v2) and the nominal image
  /// Jacobian at the tip's estimated position (px/m). Returns the tip velocity (m/s), within the
  /// speed limit. While the output is limited, the integral does not grow (anti-windup). A
  /// non-finite error or Jacobian gives zero, the integral kept.
  Eigen::Vector3d step(const Eigen::Vector4d& error_px, const Eigen::Matrix<double, 4, 3>& jacobian_px_per_m, double dt_s);
  /// Forgets the integral (a new target).
  void reset() { integral_m_s_.setZero(), cartesian_error_m_.setZero(), saturated_ = false; }

  const Eigen::Vector3d& integral_m_times_s() const { return integral_m_s_; }
  /// Ĵ⁺e of the last step (m): the error the hand can act on, in Cartesian terms.
  const Eigen::Vector3d& cartesianError_m() const { return cartesian_error_m_; }
  bool saturated() const { return saturated_; }
  const ServoGains& gains() const { return gains_; }

 private:
  ServoGains gains_;
  Eigen::Vector3d integral_m_s_ = Eigen::Vector3d::Zero(), cartesian_error_m_ = Eigen::Vector3d::Zero();
  bool saturated_ = false;
};

/// Ĵ⁺e: the tip displacement (m) that, to first order, would cancel the image error.
Eigen::Vector3d cartesianError(const Eigen::Vector4d& error_px, const Eigen::Matrix<double, 4, 3>& jacobian_px_per_m);

/// Joint velocities (rad/s of the readings q) that move the tip at `tip_velocity_m_s`: the finger
/// Jacobian inverted (damped near its singularities, where it stretches or folds), scaled as a
/// whole so that every joint is within its speed limit, and each joint slowed so that it stops at
/// its limit within `dt_s` rather than run into it.
Eigen::Vector3d jointVelocityFor(const FingerKinematics& finger, const Eigen::Vector3d& q_rad,
                                 const Eigen::Vector3d& tip_velocity_m_s, double dt_s);

}  // namespace rhecs
