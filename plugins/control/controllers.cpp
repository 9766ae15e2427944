#include "controllers.hpp"

#include <cmath>

#include "rhecs/domain/triangulation.hpp"

namespace rhecs::control {

std::optional<Eigen::Vector4d> offsetInImages(const StereoRig& rig, const Eigen::Vector4d& seen_px, const Eigen::Vector3d& offset_m) {
  if (offset_m.isZero()) return seen_px;  // what was seen, untouched by the model
  const Triangulated at =
      triangulateMidpoint(rig.camera[0].backProject(seen_px.head<2>()), rig.camera[1].backProject(seen_px.tail<2>()));
  if (!at.point_m) return std::nullopt;
  const auto from = rig.observe(*at.point_m), to = rig.observe(*at.point_m + offset_m);
  if (!from || !to) return std::nullopt;
  return Eigen::Vector4d(seen_px + (*to - *from));
}

void VisualServo::setGoal(const Eigen::Vector4d& goal_px) {
  goal_px_ = goal_px;
  law_.reset();
  window_.clear(), unseen_s_ = 0;
}

ControlStep VisualServo::step(const std::optional<Eigen::Vector4d>& tip_px, const Eigen::Vector3d& joints_rad, double dt_s) {
  ControlStep s;
  s.command.mode = JointCommandMode::Velocity;  // zero: hold where it is
  if (!tip_px) {
    // Lost: hold, and give up after the timeout. The integral is kept for when it is seen again.
    unseen_s_ += dt_s, window_.clear();
    if (unseen_s_ > arrival_.lost_timeout_s)
      s.failure = formatted("the fingertip has not been seen by both cameras for %.2f s", unseen_s_);
    return s;
  }
  unseen_s_ = 0;
  const Eigen::Vector4d e = *tip_px - goal_px_;
  // Ĵ at the tip as the believed finger places it: only the transient depends on it.
  const Eigen::Matrix<double, 4, 3> J = rig_.jacobian(finger_.forward(joints_rad));
  const Eigen::Vector3d v = law_.step(e, J, dt_s);
  s.command.value = jointVelocityFor(finger_, joints_rad, v, dt_s);
  // The part of the error the hand can act on, Ĵ Ĵ⁺ e: a goal placed through the believed rig
  // (an offset from what was seen) need not be a pair of image points of any one 3-D point, and
  // the loop comes to rest where only that inconsistent (epipolar) part is left.
  const Eigen::Vector4d actionable = J * law_.cartesianError_m();
  s.error_px = actionable.cwiseAbs().maxCoeff();
  // Arrived: over the last `frames` frames, the mean error is within the tolerance and it has
  // stopped changing (means, so that pixel noise on single frames neither blocks nor fakes it).
  window_.push_back(actionable);
  if (static_cast<int>(window_.size()) > arrival_.frames) window_.pop_front();
  const int n = static_cast<int>(window_.size()), half = n / 2;
  if (n >= arrival_.frames && half > 0) {
    Eigen::Vector4d all = Eigen::Vector4d::Zero(), older = Eigen::Vector4d::Zero(), newer = Eigen::Vector4d::Zero();
    for (int i = 0; i < n; ++i) all += window_[i], (i < half ? older : newer) += window_[i];
    // The halves' centres are n/2 frames apart.
    const Eigen::Vector4d rate = (newer / (n - half) - older / half) / (0.5 * n * dt_s);
    s.arrived = (all / n).cwiseAbs().maxCoeff() <= arrival_.error_px && rate.cwiseAbs().maxCoeff() <= arrival_.rate_px_s;
  }
  return s;
}

bool ModelBased::setGoal(const Eigen::Vector3d& goal_m, const Eigen::Vector3d& joints_rad) {
  settled_ = 0, failure_.clear(), goal_rad_.reset();
  const IkSolution ik = finger_.inverseNearest(goal_m, joints_rad);
  if (!ik.ok()) failure_ = "the goal is unreachable for the believed finger: " + ik.reason;
  else goal_rad_ = *ik.joints_rad;
  return ik.ok();
}

ControlStep ModelBased::step(const Eigen::Vector3d& joints_rad) {
  ControlStep s;
  s.command.mode = JointCommandMode::Position;
  s.command.value = goal_rad_.value_or(joints_rad);  // no goal: hold where it is
  s.failure = failure_;
  if (!goal_rad_) return s;
  settled_ = (joints_rad - *goal_rad_).cwiseAbs().maxCoeff() <= arrival_.joint_rad ? settled_ + 1 : 0;
  s.arrived = settled_ >= arrival_.frames;
  return s;
}

std::optional<Eigen::Vector4d> seenByBoth(const PixelFeatures& f, const std::string& name) {
  const StereoPoint* p = f.find(name);
  if (!p || !p->bothValid()) return std::nullopt;
  return Eigen::Vector4d(p->at[0].x(), p->at[0].y(), p->at[1].x(), p->at[1].y());
}

StageContract& declareServoParams(StageContract& c) {
  return c.param("k_p_per_s", 12.0, "proportional gain").range(0.01, 100).unit("1/s")
      .param("k_i_per_s2", 36.0, "integral gain").range(0, 1000).unit("1/s^2")
      .param("max_speed_m_s", 0.05, "tip speed limit").range(0.001, 1).unit("m/s")
      .param("arrive_px", 0.05, "arrived when the mean image error (the part the hand can act on) over arrive_frames is "
             "within this").range(0.001, 50).unit("px")
      .param("arrive_rate_px_s", 1.0, "... and its rate of change within this").range(0.001, 1000).unit("px/s")
      .param("lost_timeout_s", 0.5, "the fingertip unseen this long is a failure").range(0.01, 100).unit("s")
      .param("arrive_frames", 10, "frames the arrival test must hold").range(1, 1000);
}

StageContract& declareArrivalParams(StageContract& c) {
  return c.param("arrive_rad", 0.002, "arrived when every joint is within this of its target").range(1e-5, 1).unit("rad")
      .param("arrive_frames", 10, "frames the arrival test must hold").range(1, 1000);
}

ServoGains servoGains(const Config& c) {
  ServoGains g;
  g.k_p_per_s = c.param<double>("k_p_per_s");
  g.k_i_per_s2 = c.param<double>("k_i_per_s2");
  g.max_speed_m_s = c.param<double>("max_speed_m_s");
  return g;
}

ArrivalTest arrivalTest(const Config& c, bool servo) {
  ArrivalTest a;
  a.frames = c.param<int>("arrive_frames");
  if (!servo) {
    a.joint_rad = c.param<double>("arrive_rad");
    return a;
  }
  a.error_px = c.param<double>("arrive_px");
  a.rate_px_s = c.param<double>("arrive_rate_px_s");
  a.lost_timeout_s = c.param<double>("lost_timeout_s");
  return a;
}

ControlStatus statusOf(const ControlStep& s, const Target& target) {
  ControlStatus st;
  st.target_id = target.id;
  st.arrived = s.arrived;
  st.error_px = s.error_px;
  st.failure = s.failure;
  return st;
}

}  // namespace rhecs::control
