#include "hand_model.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace rhecs::sim {

HandModel::HandModel(const HandModelParams& params, const Eigen::Vector3d& initial_rad)
    : p_(params), motor_(params.limits.clamp(initial_rad)), link_(motor_) {
  cmd_.mode = JointCommandMode::Position;
  cmd_.value = motor_;
}

void HandModel::command(const JointCommand& cmd) {
  if (!cmd.value.allFinite())
    throw std::invalid_argument("joint command is not finite: (" + std::to_string(cmd.value[0]) + ", " +
                                std::to_string(cmd.value[1]) + ", " + std::to_string(cmd.value[2]) + ")");
  cmd_ = cmd;
}

void HandModel::hold() {
  cmd_.mode = JointCommandMode::Position;
  cmd_.value = motor_;
}

void HandModel::step() {
  const double dt = 1.0 / p_.loop_rate_hz;
  // Position: move towards the target as fast as allowed (dead-beat, rate-limited).
  // Velocity: the commanded rate, limited. Either way the limits clamp the motor.
  Eigen::Vector3d v = cmd_.mode == JointCommandMode::Position ? Eigen::Vector3d((cmd_.value - motor_) / dt) : cmd_.value;
  const Eigen::Vector3d asked = v;
  v = p_.limits.clampSpeed(v);
  speed_limited_steps_ += (v - asked).cwiseAbs().maxCoeff() > 1e-9 * p_.limits.max_speed_rad_s.maxCoeff();
  const Eigen::Vector3d next = p_.limits.clamp(motor_ + v * dt);
  position_limited_steps_ += (next - (motor_ + v * dt)).cwiseAbs().maxCoeff() > 1e-12;
  velocity_ = (next - motor_) / dt;
  motor_ = next;
  // Backlash: the link follows the motor only once the dead band is taken up.
  for (int j = 0; j < 3; ++j) {
    const double half = p_.backlash_rad[j] / 2, gap = motor_[j] - link_[j];
    if (gap > half) link_[j] = motor_[j] - half;
    else if (gap < -half) link_[j] = motor_[j] + half;
  }
  link_ = p_.limits.clamp(link_);
  ++steps_;
}

void HandModel::advanceTo(double t_s) {
  if (!(t_s < 1e12)) throw std::invalid_argument("the joint loop cannot run to t = " + std::to_string(t_s) + " s");
  // Steps whose end time is not after t: floor(t · rate), with a guard against rounding.
  const auto target = static_cast<std::uint64_t>(std::floor(t_s * p_.loop_rate_hz + 1e-9));
  while (steps_ < target) step();
}

Eigen::Vector3d HandModel::measured() const {
  if (p_.encoder_noise_rad <= 0) return motor_;
  // Deterministic per (seed, step): the same run reads the same noise.
  Eigen::Vector3d noisy = motor_;
  for (int j = 0; j < 3; ++j) {
    std::uint64_t x = p_.seed * 0x9e3779b97f4a7c15ULL + steps_ * 3 + static_cast<std::uint64_t>(j) + 1;
    auto next = [&] {
      x += 0x9e3779b97f4a7c15ULL;
      std::uint64_t z = x;
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
      return static_cast<double>((z ^ (z >> 31)) >> 11) * 0x1.0p-53 + 0x1.0p-54;
    };
    const double u1 = next(), u2 = next();
    noisy[j] += p_.encoder_noise_rad * std::sqrt(-2 * std::log(u1)) * std::cos(2 * M_PI * u2);
  }
  return noisy;
}

}  // namespace rhecs::sim
