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
  s.goal_px = goal_px_;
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
  window_.push(actionable);
  s.recent = window_.summary(std::min(window_.size(), kReportFrames));
  s.arrived = arrived(dt_s);
  return s;
}

// Two ways to arrive (domain/README.md §5.7). Converged: over the last `frames` frames the mean
// error is within the tolerance and has stopped changing (means, so that pixel noise on single
// frames neither blocks nor fakes it). Hunting: with backlash the integral drives the motor
// across the dead band, the link jumps past the goal, and the tip hunts about it: each joint's
// error a square wave of ± a few tenths of a pixel with a period of one to two seconds, so that
// no short window's mean holds near zero; the joints jump in turn, so that neither does every
// coordinate at once. The loop is then as near as the hand lets it be: every frame of the last
// `band_frames` within `band_px`, and a coordinate on both sides of the goal by the tolerance (a
// tip still coming in, or stuck away from the goal, has not crossed it; without backlash the
// converged test holds first). It arrives on a frame within half the largest error of those
// frames (or the tolerance): a joint passing through the goal, the others at the ends of their
// swings.
bool VisualServo::arrived(double dt_s) const {
  const int n = window_.size();
  const bool converged = n >= arrival_.frames &&
                         window_.mean(arrival_.frames).cwiseAbs().maxCoeff() <= arrival_.error_px &&
                         (window_.drift(arrival_.frames) / (0.5 * arrival_.frames * dt_s)).cwiseAbs().maxCoeff() <= arrival_.rate_px_s;
  if (converged || n < arrival_.band_frames) return converged;
  const Eigen::Vector4d lo = window_.lowest(arrival_.band_frames), hi = window_.highest(arrival_.band_frames);
  const double largest = lo.cwiseAbs().cwiseMax(hi.cwiseAbs()).maxCoeff();
  const bool hunting = (lo.array() <= -arrival_.error_px && hi.array() >= arrival_.error_px).any();
  return largest <= arrival_.band_px && hunting &&
         window_.newest().cwiseAbs().maxCoeff() <= std::max(arrival_.error_px, 0.5 * largest);
}

void ErrorWindow::push(const Eigen::Vector4d& e_px) {
  e_.push_back(e_px);
  if (size() > capacity_) e_.pop_front();
}

Eigen::Vector4d ErrorWindow::mean(int n) const {
  Eigen::Vector4d sum = Eigen::Vector4d::Zero();
  for (int i = size() - n; i < size(); ++i) sum += e_[i];
  return sum / n;
}

Eigen::Vector4d ErrorWindow::drift(int n) const {
  const int half = n / 2, first = size() - n;
  Eigen::Vector4d older = Eigen::Vector4d::Zero(), newer = Eigen::Vector4d::Zero();
  for (int i = 0; i < n; ++i) (i < half ? older : newer) += e_[first + i];
  return half > 0 ? Eigen::Vector4d(newer / (n - half) - older / half) : Eigen::Vector4d::Zero();
}

Eigen::Vector4d ErrorWindow::lowest(int n) const {
  Eigen::Vector4d m = e_.back();
  for (int i = size() - n; i < size(); ++i) m = m.cwiseMin(e_[i]);
  return m;
}

Eigen::Vector4d ErrorWindow::highest(int n) const {
  Eigen::Vector4d m = e_.back();
  for (int i = size() - n; i < size(); ++i) m = m.cwiseMax(e_[i]);
  return m;
}

RecentError ErrorWindow::summary(int n) const {
  RecentError r;
  if (n <= 0) return r;
  const Eigen::Vector4d lo = lowest(n), hi = highest(n), mid = 0.5 * (lo + hi);
  int k = 0;  // the coordinate that moved most
  r.amplitude_px = (0.5 * (hi - lo)).maxCoeff(&k);
  r.mean_px = mean(n).cwiseAbs().maxCoeff();
  r.drift_px = drift(n).cwiseAbs().maxCoeff();
  r.frames = n;
  // Swings between the quarters of its range nearest each extreme: a ramp or a decay swings
  // once, a limit cycle at every jump.
  int side = 0;
  for (int i = size() - n; i < size(); ++i) {
    const double x = (e_[i][k] - mid[k]) / std::max(r.amplitude_px, 1e-12);
    const int now = x > 0.5 ? 1 : x < -0.5 ? -1 : side;
    r.swings += side != 0 && now != side;
    side = now;
  }
  return r;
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
      .param("arrive_px", 0.05, "arrived (converged) when the mean image error (the part the hand can act on) over "
             "arrive_frames is within this").range(0.001, 50).unit("px")
      .param("arrive_rate_px_s", 1.0, "... and its rate of change within this").range(0.001, 1000).unit("px/s")
      .param("arrive_band_px", 0.5, "or arrived (hunting about the goal: backlash) when every frame's error over "
             "arrive_band_frames is within this and a coordinate's on both sides of the goal by arrive_px, on a frame "
             "whose error is within half the largest of them (or arrive_px)").range(0.001, 50).unit("px")
      .param("arrive_band_frames", 60, "frames the hunting test looks back over").range(2, 1000)
      .param("lost_timeout_s", 0.5, "the fingertip unseen this long is a failure").range(0.01, 100).unit("s")
      .param("arrive_frames", 10, "frames the converged test's mean and rate are over").range(1, 1000);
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
  a.band_px = c.param<double>("arrive_band_px");
  a.band_frames = c.param<int>("arrive_band_frames");
  a.lost_timeout_s = c.param<double>("lost_timeout_s");
  return a;
}

ControlStatus statusOf(const ControlStep& s, const Target& target) {
  ControlStatus st;
  st.target_id = target.id;
  st.arrived = s.arrived;
  st.error_px = s.error_px;
  st.recent = s.recent;
  st.goal_px = s.goal_px;
  st.failure = s.failure;
  return st;
}

}  // namespace rhecs::control
