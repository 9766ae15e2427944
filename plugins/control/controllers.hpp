#pragma once
// The two ways of bringing the fingertip to a goal (domain/README.md §5.2, §5.3), as
// framework-free classes the control stages wrap:
//   * VisualServo: closed loop on the measured image error e = g(tip) − g(goal);
//   * ModelBased: IK of a goal point (triangulated upstream, in the graph) through the believed
//     finger, move there (open loop with respect to vision).
// And what both stages share: the goal's reference measurement, the frame period, parameters.
#include <Eigen/Core>
#include <algorithm>
#include <deque>
#include <limits>
#include <optional>
#include <string>

#include "rhecs/domain/control.hpp"
#include "rhecs/domain/finger_kinematics.hpp"
#include "rhecs/domain/stereo_rig.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/engine/config.hpp"
#include "rhecs/engine/contract.hpp"
#include "rhecs/engine/stage.hpp"

namespace rhecs::control {

/// What a controller says after a step.
struct ControlStep {
  JointCommand command;
  double error_px = std::numeric_limits<double>::quiet_NaN();  ///< VisualServo: the largest coordinate of Ĵ Ĵ⁺ e
  RecentError recent;    ///< VisualServo: that error over its last frames (up to 2 s)
  std::optional<Eigen::Vector4d> goal_px;  ///< VisualServo: the goal it drives the tip to, distorted pixels (u1, v1, u2, v2)
  bool arrived = false;  ///< at the goal, by the controller's own test
  std::string failure;   ///< non-empty: the controller cannot go on (unreachable, lost too long)
};

struct ArrivalTest {
  double error_px = 0.05;       ///< converged: the mean image error over `frames` frames, every coordinate
  double rate_px_s = 1.0;       ///< and its rate of change over them (the newer half's mean against the older's)
  double band_px = 0.5;         ///< or hunting (backlash): every frame's error within this over `band_frames`,
  int band_frames = 60;         ///< a coordinate on both sides of the goal, the newest within half the largest
  double joint_rad = 0.002;     ///< model-based: every joint within this of its target
  int frames = 10;              ///< frames the test must hold
  double lost_timeout_s = 0.5;  ///< the tip unseen this long: failure
};

/// The last frames' image errors (u1, v1, u2, v2), newest last, and the figures the arrival test
/// and a timeout's message are made of.
class ErrorWindow {
 public:
  explicit ErrorWindow(int capacity) : capacity_(std::max(capacity, 1)) {}
  void push(const Eigen::Vector4d& e_px);
  void clear() { e_.clear(); }
  int size() const { return static_cast<int>(e_.size()); }
  const Eigen::Vector4d& newest() const { return e_.back(); }
  /// Over the newest n frames (1 ≤ n ≤ size()), every coordinate: the mean; the newer half's
  /// mean less the older half's (the halves' centres are n/2 frames apart); the least, the greatest.
  Eigen::Vector4d mean(int n) const;
  Eigen::Vector4d drift(int n) const;
  Eigen::Vector4d lowest(int n) const;
  Eigen::Vector4d highest(int n) const;
  /// The newest n frames' figures, for a message.
  RecentError summary(int n) const;

 private:
  int capacity_;
  std::deque<Eigen::Vector4d> e_;
};

/// The image coordinates of the point `offset_m` (world) away from the one seen at `seen_px`:
/// g_seen + ĝ(r̂ + Δ) − ĝ(r̂), ĝ the believed rig's projection and r̂ the point triangulated through
/// it. A calibration error moves the result by about that error times |Δ| only.
std::optional<Eigen::Vector4d> offsetInImages(const StereoRig& rig, const Eigen::Vector4d& seen_px, const Eigen::Vector3d& offset_m);

/// The closed loop: ṙ = −(k_p Ĵ⁺e + k_i ∫Ĵ⁺e) (paper §9; domain/README.md §5.3), as joint velocities.
class VisualServo {
 public:
  VisualServo(const StereoRig& rig, const FingerKinematics& finger, const ServoGains& gains, const ArrivalTest& arrival)
      : rig_(rig), finger_(finger), law_(gains), arrival_(arrival),
        window_(std::max({arrival.frames, arrival.band_frames, kReportFrames})) {}
  /// A new goal, in distorted pixels (u1, v1, u2, v2): the integral and the arrival test start afresh.
  void setGoal(const Eigen::Vector4d& goal_px);
  /// The same goal, measured anew (a moving target): the loop goes on.
  void moveGoal(const Eigen::Vector4d& goal_px) { goal_px_ = goal_px; }
  /// One frame: the tip's pixels when both cameras see it, the joints, the time step.
  ControlStep step(const std::optional<Eigen::Vector4d>& tip_px, const Eigen::Vector3d& joints_rad, double dt_s);

 private:
  StereoRig rig_;
  FingerKinematics finger_;
  VisualServoLaw law_;
  ArrivalTest arrival_;
  Eigen::Vector4d goal_px_ = Eigen::Vector4d::Zero();
  // The figures a status reports are over the last 2 s (at 60 Hz): longer than a backlash limit
  // cycle's period, so that they are the cycle's, not those of its latest jump.
  static constexpr int kReportFrames = 120;
  ErrorWindow window_;  // the last errors the hand can act on, enough for the tests and the report
  double unseen_s_ = 0;

  bool arrived(double dt_s) const;
};

/// The open loop's last step: the IK solution nearest the current joints, commanded as position
/// targets; arrived when the joints have settled there. An unreachable goal is never commanded.
class ModelBased {
 public:
  ModelBased(const FingerKinematics& finger, const ArrivalTest& arrival) : finger_(finger), arrival_(arrival) {}
  /// A new goal point (world, m): solved at once; false (and failure()) when it is unreachable.
  bool setGoal(const Eigen::Vector3d& goal_m, const Eigen::Vector3d& joints_rad);
  ControlStep step(const Eigen::Vector3d& joints_rad);
  const std::string& failure() const { return failure_; }

 private:
  FingerKinematics finger_;
  ArrivalTest arrival_;
  std::optional<Eigen::Vector3d> goal_rad_;
  std::string failure_;
  int settled_ = 0;
};

/// The pixel pair of a feature seen by both cameras, (u1, v1, u2, v2); none otherwise.
std::optional<Eigen::Vector4d> seenByBoth(const PixelFeatures& features, const std::string& name);

/// The measurement a target's goal is defined from: the packet of the target's reference frame,
/// kept from the frame it arrived with (the task fixes its goals by what was seen then, and
/// the object it then carries, or the finger over it, hides it later).
template <class Points>
class ReferenceMeasurement {
 public:
  /// Call on every frame with the target and this frame's packet of points. Returns the
  /// reference frame's points, or null when this stage never saw that frame.
  const Points* update(const Target& target, std::uint64_t frame, const Packet* current) {
    if (target.reference_frame == frame && current && !current->empty()) kept_ = *current, frame_ = frame;
    return !kept_.empty() && frame_ == target.reference_frame ? &kept_.get<Points>() : nullptr;
  }

 private:
  Packet kept_;
  std::uint64_t frame_ = 0;
};

/// The time since the previous frame a stage saw: the nominal period on the first frame, or when
/// the clock did not advance; longer when a realtime clock dropped frames.
class FramePeriod {
 public:
  explicit FramePeriod(double nominal_s) : nominal_s_(nominal_s) {}
  double since(double time_s) {
    const double dt = last_s_ && time_s > *last_s_ ? time_s - *last_s_ : nominal_s_;
    last_s_ = time_s;
    return dt;
  }

 private:
  double nominal_s_;
  std::optional<double> last_s_;
};

/// The ports every controller stage has, in this order: the task's target, what the controller
/// measures the goal by (`Measured` on port `name`), the joints; the command and the status.
template <class Measured>
StageContract& declareControllerPorts(StageContract& c, const char* name, const char* doc, const char* command_doc) {
  c.input<Target>("target", "the task's target: goal, grip, phase");
  c.template input<Measured>(name, doc);
  return c.input<JointState>("joints", "measured joint readings at the frame")
      .output<JointCommand>("command", command_doc)
      .output<ControlStatus>("status", "arrived, or failed and why, for this frame's target");
}

/// The parameters of each controller stage, declared in one place each, and read back.
StageContract& declareServoParams(StageContract& c);
StageContract& declareArrivalParams(StageContract& c);
ServoGains servoGains(const Config& c);
ArrivalTest arrivalTest(const Config& c, bool servo);

/// The status of a step for the target it was about.
ControlStatus statusOf(const ControlStep& s, const Target& target);

}  // namespace rhecs::control
