#include "controllers.hpp"

#include <cmath>

#include "rhecs/domain/triangulation.hpp"

namespace rhecs::control {

std::optional<Eigen::Vector3d> triangulatePixels(const StereoRig& rig, const Eigen::Vector4d& px) {
  const Triangulated t = triangulateMidpoint(rig.camera[0].backProject(px.head<2>()), rig.camera[1].backProject(px.tail<2>()));
  return t.point_m;
}

std::optional<Eigen::Vector4d> offsetInImages(const StereoRig& rig, const Eigen::Vector4d& seen_px, const Eigen::Vector3d& offset_m) {
  if (offset_m.isZero()) return seen_px;  // what was seen, untouched by the model
  const auto at = triangulatePixels(rig, seen_px);
  if (!at) return std::nullopt;
  const auto from = rig.observe(*at), to = rig.observe(*at + offset_m);
  if (!from || !to) return std::nullopt;
  return Eigen::Vector4d(seen_px + (*to - *from));
}

std::string seconds(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f s", s);
  return b;
}

void VisualServo::setTarget(const Eigen::Vector4d& target_px) {
  target_px_ = target_px;
  law_.reset();
  window_.clear(), unseen_s_ = 0;
}

ControlStep VisualServo::step(const Observation& o) {
  ControlStep s;
  s.command.mode = JointCommandMode::Velocity;  // zero: hold where it is
  if (!o.tip_px) {
    // Lost: hold, and give up after the timeout. The integral is kept for when it is seen again.
    unseen_s_ += o.dt_s, window_.clear();
    if (unseen_s_ > arrival_.lost_timeout_s)
      s.failure = "the fingertip has not been seen by both cameras for " + seconds(unseen_s_);
    return s;
  }
  unseen_s_ = 0;
  const Eigen::Vector4d e = *o.tip_px - target_px_;
  // Ĵ at the tip as the believed finger places it: only the transient depends on it.
  const Eigen::Matrix<double, 4, 3> J = rig_.jacobian(finger_.forward(o.joints_rad));
  const Eigen::Vector3d v = law_.step(e, J, o.dt_s);
  s.command.value = jointVelocityFor(finger_, o.joints_rad, v, o.dt_s);
  // The part of the error the hand can act on, Ĵ Ĵ⁺ e: a target placed through the believed rig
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
    const Eigen::Vector4d rate = (newer / (n - half) - older / half) / (0.5 * n * o.dt_s);
    s.arrived = (all / n).cwiseAbs().maxCoeff() <= arrival_.error_px && rate.cwiseAbs().maxCoeff() <= arrival_.rate_px_s;
  }
  return s;
}

void ModelBased::setTarget(const Eigen::Vector4d& target_px) {
  target_m_ = triangulatePixels(rig_, target_px);
  goal_rad_.reset(), settled_ = 0;
  failure_ = target_m_ ? "" : "the target's rays through the believed rig do not meet";
}

ControlStep ModelBased::step(const Observation& o) {
  ControlStep s;
  s.command.mode = JointCommandMode::Position;
  s.command.value = goal_rad_.value_or(o.joints_rad);
  if (!failure_.empty()) {
    s.failure = failure_;
    s.command.value = o.joints_rad;
    return s;
  }
  if (!goal_rad_) {
    const IkSolution ik = finger_.inverseNearest(*target_m_, o.joints_rad);
    if (!ik.ok()) {
      failure_ = "the target is unreachable for the believed finger: " + ik.reason;
      s.failure = failure_;
      s.command.value = o.joints_rad;  // never commanded: hold
      return s;
    }
    goal_rad_ = *ik.joints_rad;
    s.command.value = *goal_rad_;
  }
  settled_ = (o.joints_rad - *goal_rad_).cwiseAbs().maxCoeff() <= arrival_.joint_rad ? settled_ + 1 : 0;
  s.arrived = settled_ >= arrival_.frames;
  return s;
}

std::optional<Eigen::Vector4d> seenByBoth(const PixelFeatures& f, const std::string& name) {
  const StereoPoint* p = f.find(name);
  if (!p || !p->bothValid()) return std::nullopt;
  return Eigen::Vector4d(p->at[0].x(), p->at[0].y(), p->at[1].x(), p->at[1].y());
}

StageContract& declareControllerParams(StageContract& c, bool with_servo_gains) {
  if (with_servo_gains)
    c.param("k_p_per_s", 12.0, "visual servo: proportional gain").range(0.01, 100).unit("1/s")
        .param("k_i_per_s2", 36.0, "visual servo: integral gain").range(0, 1000).unit("1/s^2")
        .param("max_speed_m_s", 0.05, "visual servo: tip speed limit").range(0.001, 1).unit("m/s")
        .param("arrive_px", 0.05, "visual servo: arrived when the mean image error (the part the hand can act on) over "
               "arrive_frames is within this").range(0.001, 50).unit("px")
        .param("arrive_rate_px_s", 1.0, "visual servo: ... and its rate of change within this").range(0.001, 1000).unit("px/s")
        .param("lost_timeout_s", 0.5, "visual servo: the fingertip unseen this long is a failure").range(0.01, 100).unit("s");
  return c.param("arrive_rad", 0.002, "model based: arrived when every joint is within this of its target").range(1e-5, 1).unit("rad")
      .param("arrive_frames", 10, "frames the arrival test must hold").range(1, 1000);
}

std::unique_ptr<Controller> makeController(ControllerKind kind, const Config& c, const StereoRig& rig, const FingerKinematics& finger) {
  ArrivalTest arrival;
  arrival.joint_rad = c.param<double>("arrive_rad");
  arrival.frames = c.param<int>("arrive_frames");
  if (kind == ControllerKind::ModelBased) return std::make_unique<ModelBased>(rig, finger, arrival);
  arrival.error_px = c.param<double>("arrive_px");
  arrival.rate_px_s = c.param<double>("arrive_rate_px_s");
  arrival.lost_timeout_s = c.param<double>("lost_timeout_s");
  ServoGains g;
  g.k_p_per_s = c.param<double>("k_p_per_s");
  g.k_i_per_s2 = c.param<double>("k_i_per_s2");
  g.max_speed_m_s = c.param<double>("max_speed_m_s");
  return std::make_unique<VisualServo>(rig, finger, g, arrival);
}

}  // namespace rhecs::control
