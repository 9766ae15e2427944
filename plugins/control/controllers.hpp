#pragma once
// The two ways of bringing the fingertip to a target seen by both cameras (SPEC §5), behind
// one interface so that a task (control.pick_place) or a reach stage can use either:
//   * VisualServo: closed loop on the measured image error e = g(tip) − g(target);
//   * ModelBased: triangulate the target through the believed rig, IK through the believed
//     finger, move there (open loop with respect to vision).
// Both get the same observation each frame and say whether they have arrived.
#include <Eigen/Core>
#include <deque>
#include <memory>
#include <optional>
#include <string>

#include "rhecs/domain/control.hpp"
#include "rhecs/domain/finger_kinematics.hpp"
#include "rhecs/domain/stereo_rig.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/engine/config.hpp"
#include "rhecs/engine/contract.hpp"

namespace rhecs::control {

/// What a controller sees of one frame.
struct Observation {
  std::optional<Eigen::Vector4d> tip_px;  ///< (u1, v1, u2, v2), distorted pixels; none when not seen by both
  Eigen::Vector3d joints_rad = Eigen::Vector3d::Zero();  ///< measured joint readings
  double dt_s = 0;                                       ///< the frame period
};

struct ControlStep {
  JointCommand command;
  double error_px = 0;   ///< VisualServo: the largest coordinate of the error the hand can act on, Ĵ Ĵ⁺ e; else 0
  bool arrived = false;  ///< at the target, by the controller's own test
  std::string failure;   ///< non-empty: the controller cannot go on (unreachable, lost too long)
};

struct ArrivalTest {
  double error_px = 0.05;       ///< the mean image error over `frames` frames, every coordinate
  double rate_px_s = 1.0;       ///< and its rate of change over them (the newer half's mean against the older's)
  double joint_rad = 0.002;     ///< model-based: every joint within this of its target
  int frames = 10;              ///< frames the test must hold
  double lost_timeout_s = 0.5;  ///< the tip unseen this long: failure
};

class Controller {
 public:
  virtual ~Controller() = default;
  /// A new target: its image position (u1, v1, u2, v2), distorted pixels, as measured.
  virtual void setTarget(const Eigen::Vector4d& target_px) = 0;
  virtual ControlStep step(const Observation& o) = 0;
};

/// The image coordinates of the point `offset_m` (world) away from the one seen at `seen_px`:
/// g_seen + ĝ(r̂ + Δ) − ĝ(r̂), ĝ the believed rig's projection and r̂ the point triangulated through
/// it. A calibration error moves the result by about that error times |Δ| only.
std::optional<Eigen::Vector4d> offsetInImages(const StereoRig& rig, const Eigen::Vector4d& seen_px, const Eigen::Vector3d& offset_m);
/// "1.25 s", for messages.
std::string seconds(double s);

/// The midpoint triangulation of a pixel pair through `rig` (undistorted first).
std::optional<Eigen::Vector3d> triangulatePixels(const StereoRig& rig, const Eigen::Vector4d& px);

class VisualServo : public Controller {
 public:
  VisualServo(const StereoRig& rig, const FingerKinematics& finger, const ServoGains& gains, const ArrivalTest& arrival)
      : rig_(rig), finger_(finger), law_(gains), arrival_(arrival) {}
  void setTarget(const Eigen::Vector4d& target_px) override;
  ControlStep step(const Observation& o) override;

 private:
  StereoRig rig_;
  FingerKinematics finger_;
  VisualServoLaw law_;
  ArrivalTest arrival_;
  Eigen::Vector4d target_px_ = Eigen::Vector4d::Zero();
  std::deque<Eigen::Vector4d> window_;  // the last `frames` errors the hand can act on
  double unseen_s_ = 0;
};

class ModelBased : public Controller {
 public:
  ModelBased(const StereoRig& rig, const FingerKinematics& finger, const ArrivalTest& arrival)
      : rig_(rig), finger_(finger), arrival_(arrival) {}
  void setTarget(const Eigen::Vector4d& target_px) override;
  ControlStep step(const Observation& o) override;

 private:
  StereoRig rig_;
  FingerKinematics finger_;
  ArrivalTest arrival_;
  std::optional<Eigen::Vector3d> target_m_;
  std::optional<Eigen::Vector3d> goal_rad_;
  std::string failure_;
  int settled_ = 0;
};

/// The pixel pair of a feature seen by both cameras, (u1, v1, u2, v2); none otherwise.
std::optional<Eigen::Vector4d> seenByBoth(const PixelFeatures& features, const std::string& name);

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

/// A controller's view of the frame: the fingertip's pixels, the joints, the time step.
inline Observation observe(const PixelFeatures& features, const std::string& tip, const JointState& joints, double dt_s) {
  Observation o;
  o.tip_px = seenByBoth(features, tip);
  o.joints_rad = joints.position_rad;
  o.dt_s = dt_s;
  return o;
}

enum class ControllerKind { VisualServo, ModelBased };

/// The parameters every stage that drives the fingertip with a Controller shares: gains, speed
/// limit, arrival test, lost timeout. Declared in one place, read by makeController.
StageContract& declareControllerParams(StageContract& c, bool with_servo_gains);
/// The controller of `kind` over the believed rig and finger, from those parameters.
std::unique_ptr<Controller> makeController(ControllerKind kind, const Config& c, const StereoRig& rig,
                                           const FingerKinematics& finger);

}  // namespace rhecs::control
