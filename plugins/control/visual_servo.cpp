// control.visual_servo: the closed loop (paper §9; domain/README.md §5.3). Brings the fingertip to
// the task's goal by the measured image error between them, as joint velocities within the
// finger's limits; says on `status` whether it has arrived, or cannot go on.
#include "controllers.hpp"
#include "rhecs/domain/beliefs.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::control {

class VisualServoStage : public Stage {
 public:
  static StageContract contract() {
    StageContract c = StageContract("control.visual_servo",
                         "Controller, the closed loop: u = −(k_p Ĵ⁺e + k_i ∫Ĵ⁺e) on the measured image error between the "
                         "fingertip and the target's goal (its feature as seen on the target's reference frame, or the image "
                         "coordinates it gives (a taught place), offset through the believed rig), as joint velocities within the finger's limits. Holds while the tip "
                         "is unseen; fails after lost_timeout_s.");
    declareControllerPorts<PixelFeatures>(c, "features", "the fingertip and the goal's features, distorted pixels",
                                          "joint velocities, and the target's grip")
        .resource("rig", "stereo_rig", "the believed rig (image Jacobian, offsets)")
        .resource("finger", "finger", "the believed finger (Jacobian, limits)")
        .param("tip_feature", std::string("fingertip"), "the fingertip's feature").featureOn("features");
    return declareServoParams(c);
  }
  explicit VisualServoStage(const Config& c)
      : tip_(c.param<std::string>("tip_feature")), rig_(c.resource<StereoRigBelief>("rig")->believedRig()),
        servo_(rig_, c.resource<FingerBelief>("finger")->believedFinger(), servoGains(c), arrivalTest(c, true)),
        base_rotation_(c.resource<FingerBelief>("finger")->believedFinger().geometry().baseRotation()),
        period_(1.0 / c.run().rate_hz) {}

  void process(Frame& f) override {
    const Target& target = f.in<Target>("target");
    if (!place_checked_) checkTaughtPlace(target), place_checked_ = true;
    const PixelFeatures& features = f.in<PixelFeatures>("features");
    const double dt = period_.since(f.time_s());  // a realtime clock may have dropped frames
    const PixelFeatures* reference = reference_.update(target, f.index(), f.packet("features"));
    ControlStep s;
    s.command.mode = JointCommandMode::Velocity;  // zero: hold
    if (target.hasGoal()) {
      if (const std::string why = aim(target, reference); !why.empty()) s.failure = why;
      else s = servo_.step(seenByBoth(features, tip_), joints(f), dt);
    }
    if (target.ended()) s.command.value.setZero();
    s.command.grip = target.grip;
    f.out("command", s.command);
    f.out("status", statusOf(s, target));
  }

 private:
  const Eigen::Vector3d& joints(const Frame& f) const { return f.in<JointState>("joints").position_rad; }

  /// The goal in pixels, from the reference measurement: set afresh for a new target, moved for a
  /// new measurement of the same one. Returns why not, or "".
  std::string aim(const Target& t, const PixelFeatures* reference) {
    if (t.image_px) return aimAt(t);
    if (!reference) return "no features of the target's reference frame " + std::to_string(t.reference_frame);
    if (t.id == goal_id_ && t.reference_frame == goal_frame_) return "";
    const auto seen = seenByBoth(*reference, t.feature);
    if (!seen) return "the " + t.feature + " feature was not seen by both cameras on frame " + std::to_string(t.reference_frame);
    const auto goal = offsetInImages(rig_, *seen, base_rotation_ * t.offset_m);
    if (!goal) return "the " + t.feature + " feature's rays through the believed rig do not meet";
    if (t.id != goal_id_) servo_.setGoal(*goal);
    else servo_.moveGoal(*goal);
    goal_id_ = t.id, goal_frame_ = t.reference_frame;
    return "";
  }

  /// A taught place outside the cameras' images is refused on the first frame, before the task
  /// moves the finger at all.
  void checkTaughtPlace(const Target& t) const {
    if (!t.place || !t.place->taught_px) return;
    if (const std::string why = outsideImages(*t.place->taught_px); !why.empty()) throw std::runtime_error("the taught place: " + why);
  }
  std::string outsideImages(const Eigen::Vector4d& px) const {
    if (rig_.camera[0].inImage(px.head<2>()) && rig_.camera[1].inImage(px.tail<2>())) return "";
    return formatted("(%.1f, %.1f) (%.1f, %.1f) px lie outside the cameras' images", px[0], px[1], px[2], px[3]);
  }

  /// A goal given as image coordinates (a taught place): those pixels exactly when the offset is
  /// zero, else the offset from them through the believed rig; set once per target.
  std::string aimAt(const Target& t) {
    if (t.id == goal_id_) return "";
    const Eigen::Vector4d& px = *t.image_px;
    if (const std::string why = outsideImages(px); !why.empty()) return "the target's image coordinates " + why;
    const auto goal = offsetInImages(rig_, px, base_rotation_ * t.offset_m);
    if (!goal) return "the rays of the target's image coordinates through the believed rig do not meet";
    servo_.setGoal(*goal);
    goal_id_ = t.id, goal_frame_ = std::nullopt;
    return "";
  }

  std::string tip_;
  StereoRig rig_;
  VisualServo servo_;
  Eigen::Matrix3d base_rotation_;  // a target's offset is in the finger's base frame (the table's)
  FramePeriod period_;
  ReferenceMeasurement<PixelFeatures> reference_;
  std::optional<std::uint64_t> goal_id_, goal_frame_;
  bool place_checked_ = false;
};

RHECS_REGISTER_STAGE(VisualServoStage);

}  // namespace rhecs::control
