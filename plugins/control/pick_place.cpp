// control.pick_place: the paper's task (SPEC §5). The object's and the pad's image positions
// are measured on the first frame that sees both; the fingertip is then brought, phase by
// phase, to targets defined from those measurements: above the object, onto it, grasp, up,
// above the pad, down, release, up. Each target is a measured image position, offset where the
// phase needs it by a short 3-D distance mapped through the believed rig (SPEC §5: the target
// of the closed loop is always what the cameras saw, never a model's projection).
#include <cstdio>
#include <memory>

#include "controllers.hpp"
#include "rhecs/domain/beliefs.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::control {

namespace {

Eigen::Vector3d vec3(const std::vector<double>& v) { return {v[0], v[1], v[2]}; }

std::string format(const char* f, double v) {
  char b[48];
  std::snprintf(b, sizeof b, f, v);
  return b;
}
std::string pixels(double px) { return format("%.3f px", px); }
std::string radians(const Eigen::Vector3d& q) {
  char b[96];
  std::snprintf(b, sizeof b, "(%.3f, %.3f, %.3f) rad", q[0], q[1], q[2]);
  return b;
}

enum class Phase { Measure, Approach, Reach, Grasp, Lift, Carry, Place, Release, Retreat, Done, Failed };
constexpr const char* kPhaseNames[] = {"measure", "approach", "reach", "grasp", "lift", "carry", "place", "release", "retreat",
                                       "done", "failed"};

}  // namespace

class PickPlace : public Stage {
 public:
  static StageContract contract() {
    StageContract c = StageContract("control.pick_place",
                         "Task sequencer: measures the object and pad in both images, then approach, reach, grasp, lift, "
                         "carry, place, release, retreat, each phase ending when the controller has arrived. The controller "
                         "(visual_servo or model_based) is a parameter. Ends the run when done or failed.")
        .input<PixelFeatures>("features", "the fingertip, object and pad features, distorted pixels")
        .input<JointState>("joints", "measured joint readings at the frame")
        .output<JointCommand>("command", "joint velocities (visual servo) or targets (model based), and grasp/release")
        .output<TaskState>("task", "the phase, its target and the controller's image error")
        .resource("rig", "stereo_rig", "the believed rig (image Jacobian, triangulation)")
        .resource("finger", "finger", "the believed finger (Jacobian, IK)")
        .param("controller", std::string("visual_servo"), "closed loop on the image error, or model based (open loop)")
        .choices({"visual_servo", "model_based"})
        .param("tip_feature", std::string("fingertip"), "the fingertip's feature name")
        .param("object_feature", std::string("object_marker"), "the object's feature name")
        .param("pad_feature", std::string("pad"), "the place pad's feature name")
        .param("grasp_offset_m", std::vector<double>{0.006, 0, 0},
               "the tip's grasp point from the object feature (the ball's radius in front of the box's marked face)")
        .size(3).unit("m")
        .param("place_offset_m", std::vector<double>{0.01, 0, 0.01},
               "where the object feature should come to rest, from the pad feature (the marker on the box's face, "
               "from the centre of its base)")
        .size(3).unit("m")
        .param("clearance_m", 0.03, "height of the approach, lift, carry and retreat points above the grasp and place points")
        .range(0, 0.2).unit("m")
        .param("phase_timeout_s", 6.0, "a phase not done within this fails the task").range(0.1, 1000).unit("s")
        .param("end_run", true, "end the run when the task is done or has failed");
    return declareControllerParams(c, true);
  }

  explicit PickPlace(const Config& c)
      : tip_(c.param<std::string>("tip_feature")), object_(c.param<std::string>("object_feature")),
        pad_(c.param<std::string>("pad_feature")), grasp_offset_(vec3(c.param<std::vector<double>>("grasp_offset_m"))),
        place_offset_(vec3(c.param<std::vector<double>>("place_offset_m"))), up_(0, 0, c.param<double>("clearance_m")),
        phase_timeout_s_(c.param<double>("phase_timeout_s")), end_run_(c.param<bool>("end_run")),
        rig_(c.resource<StereoRigBelief>("rig")->believedRig()), period_(1.0 / c.run().rate_hz) {
    const FingerKinematics finger = c.resource<FingerBelief>("finger")->believedFinger();
    const auto kind = c.param<std::string>("controller") == "model_based" ? ControllerKind::ModelBased : ControllerKind::VisualServo;
    controller_ = makeController(kind, c, rig_, finger);
  }

  void process(Frame& f) override {
    const PixelFeatures& features = f.in<PixelFeatures>("features");
    const JointState& joints = f.in<JointState>("joints");
    const double dt = period_.since(f.time_s());  // a realtime clock may have dropped frames
    last_frame_ = f.index();
    JointCommand command;
    command.mode = JointCommandMode::Velocity;  // zero: hold
    // The frame's phase and target, as they were when it began.
    TaskState task;
    task.phase = kPhaseNames[static_cast<int>(phase_)];
    task.phase_index = static_cast<int>(phase_);
    task.phase_entered_frame = entered_frame_;
    task.target_feature = target_feature_;
    task.target_offset_m = target_offset_;
    if (phase_ != Phase::Measure && phase_ != Phase::Done && phase_ != Phase::Failed &&
        f.time_s() - entered_s_ > phase_timeout_s_)
      fail(f, "phase " + std::string(kPhaseNames[static_cast<int>(phase_)]) + " did not finish within " + seconds(phase_timeout_s_) +
                  " (image error " + pixels(last_error_px_) + ", joints " + radians(joints.position_rad) + ")");
    switch (phase_) {
      case Phase::Measure: {
        const auto object = seenByBoth(features, object_), pad = seenByBoth(features, pad_);
        if (object && pad) {
          object_px_ = *object, pad_px_ = *pad;
          enter(f, Phase::Approach);
        } else if (f.time_s() > phase_timeout_s_) {
          fail(f, "the " + std::string(!object ? object_ : pad_) + " feature was not seen by both cameras");
        }
        break;
      }
      case Phase::Grasp:
        command.grip = GripAction::Grasp;
        if (joints.grasping) enter(f, Phase::Lift);
        break;
      case Phase::Release:
        command.grip = GripAction::Release;
        if (!joints.grasping) enter(f, Phase::Retreat);
        break;
      case Phase::Done:
      case Phase::Failed:
        break;
      default: {
        const ControlStep s = controller_->step(observe(features, tip_, joints, dt));
        command = s.command;
        task.error_px = last_error_px_ = s.error_px;
        if (!s.failure.empty()) fail(f, s.failure);
        else if (s.arrived) {
          task.arrived = true;
          enter(f, static_cast<Phase>(static_cast<int>(phase_) + 1));
        }
      }
    }
    task.next_phase = kPhaseNames[static_cast<int>(phase_)];
    task.failure = failure_;
    if (phase_ == Phase::Failed) command = JointCommand{JointCommandMode::Velocity, Eigen::Vector3d::Zero(), GripAction::None};
    f.out("command", command);
    f.out("task", task);
    if ((phase_ == Phase::Done || phase_ == Phase::Failed) && end_run_) f.endOfStream();
  }

  Metrics summary() const override {
    return {{"success", phase_ == Phase::Done ? 1.0 : 0.0},
            {"phases_done", static_cast<double>(phase_ == Phase::Failed ? failed_in_ : static_cast<int>(phase_))},
            {"frames", static_cast<double>(last_frame_ + 1)}};
  }

 private:
  /// Enters a phase: sets the controller's target where the phase has one.
  void enter(Frame& f, Phase next) {
    f.log().info(std::string(kPhaseNames[static_cast<int>(phase_)]) + " -> " + kPhaseNames[static_cast<int>(next)]);
    phase_ = next, entered_s_ = f.time_s(), entered_frame_ = f.index();
    target_feature_.clear(), target_offset_.setZero();
    switch (next) {
      case Phase::Approach: aim(f, object_, object_px_, grasp_offset_ + up_); break;
      case Phase::Reach: aim(f, object_, object_px_, grasp_offset_); break;
      case Phase::Lift: aim(f, object_, object_px_, grasp_offset_ + up_); break;
      // The tip holds the object feature at grasp_offset: it places it at place_offset by going there.
      case Phase::Carry: aim(f, pad_, pad_px_, place_offset_ + grasp_offset_ + up_); break;
      case Phase::Place: aim(f, pad_, pad_px_, place_offset_ + grasp_offset_); break;
      case Phase::Retreat: aim(f, pad_, pad_px_, place_offset_ + grasp_offset_ + up_); break;
      default: break;
    }
  }
  void aim(Frame& f, const std::string& feature, const Eigen::Vector4d& seen_px, const Eigen::Vector3d& offset_m) {
    const auto target = offsetInImages(rig_, seen_px, offset_m);
    if (!target) return fail(f, "the " + feature + " feature's rays through the believed rig do not meet");
    target_feature_ = feature, target_offset_ = offset_m;
    controller_->setTarget(*target);
  }
  void fail(Frame& f, const std::string& why) {
    if (phase_ == Phase::Failed) return;
    f.log().warn(std::string(kPhaseNames[static_cast<int>(phase_)]) + " failed: " + why);
    failed_in_ = static_cast<int>(phase_);
    phase_ = Phase::Failed, failure_ = why;
  }

  std::string tip_, object_, pad_;
  Eigen::Vector3d grasp_offset_, place_offset_, up_;
  double phase_timeout_s_;
  bool end_run_;
  StereoRig rig_;
  std::unique_ptr<Controller> controller_;
  Phase phase_ = Phase::Measure;
  double entered_s_ = 0;
  std::uint64_t entered_frame_ = 0, last_frame_ = 0;
  int failed_in_ = 0;
  double last_error_px_ = 0;
  FramePeriod period_;
  Eigen::Vector4d object_px_ = Eigen::Vector4d::Zero(), pad_px_ = Eigen::Vector4d::Zero();
  std::string target_feature_, failure_;
  Eigen::Vector3d target_offset_ = Eigen::Vector3d::Zero();
};

RHECS_REGISTER_STAGE(PickPlace);
RHECS_PLUGIN(control) {}

}  // namespace rhecs::control
