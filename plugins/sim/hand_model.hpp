#pragma once
// The finger's joint servo loop (paper §9: 140 Hz; domain/README.md §5.5), with joint limits,
// maximum joint speeds, optional backlash and encoder noise. Whatever it is sent, it never leaves its limits.
#include <Eigen/Core>
#include <cstdint>

#include "rhecs/domain/finger_kinematics.hpp"
#include "rhecs/domain/types.hpp"

namespace rhecs::sim {

struct HandModelParams {
  JointLimits limits;
  double loop_rate_hz = 140.0;
  Eigen::Vector3d backlash_rad = Eigen::Vector3d::Zero();  ///< dead band between motor and link
  double encoder_noise_rad = 0.0;                          ///< standard deviation of the reading
  std::uint64_t seed = 1;
};

class HandModel {
 public:
  HandModel(const HandModelParams& params, const Eigen::Vector3d& initial_rad);

  /// Throws std::invalid_argument for a non-finite command (the caller reports where).
  void command(const JointCommand& cmd);
  /// Stop: hold the current motor position.
  void hold();
  /// Runs the loop up to time t (no-op if t is not later than now). Throws std::invalid_argument
  /// for a t that is not finite or beyond 10¹² s (the step count would overflow).
  void advanceTo(double t_s);

  double time_s() const { return static_cast<double>(steps_) / p_.loop_rate_hz; }
  const Eigen::Vector3d& motor() const { return motor_; }      ///< what the encoder sees (before noise)
  const Eigen::Vector3d& link() const { return link_; }        ///< the true joint angle
  const Eigen::Vector3d& velocity() const { return velocity_; }
  Eigen::Vector3d measured() const;                            ///< encoder reading, with noise
  std::uint64_t steps() const { return steps_; }
  /// Loop steps on which the command asked for more than a joint's speed limit, or would have
  /// taken a joint past its position limit, and the loop held it back.
  std::uint64_t speedLimitedSteps() const { return speed_limited_steps_; }
  std::uint64_t positionLimitedSteps() const { return position_limited_steps_; }
  const HandModelParams& params() const { return p_; }

 private:
  void step();
  HandModelParams p_;
  Eigen::Vector3d motor_, link_, velocity_ = Eigen::Vector3d::Zero();
  JointCommand cmd_;
  std::uint64_t steps_ = 0, speed_limited_steps_ = 0, position_limited_steps_ = 0;
};

}  // namespace rhecs::sim
