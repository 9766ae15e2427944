// control.visual_servo and control.model_based: bring the fingertip to one target feature, as
// measured in both images (SPEC §5), with the closed or the open loop. The same ports, so that
// a pipeline swaps one for the other by its type; control.pick_place uses the same controllers.
#include <cstdio>

#include "controllers.hpp"
#include "rhecs/domain/beliefs.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::control {

namespace {

StageContract reachContract(const char* type, const char* doc, bool servo) {
  StageContract c = StageContract(type, doc)
                        .input<PixelFeatures>("features", "the fingertip and target features, distorted pixels")
                        .input<JointState>("joints", "measured joint readings at the frame")
                        .output<JointCommand>("command", servo ? "joint velocities" : "joint targets")
                        .output<TaskState>("task", "phase (wait, reach, then done or failed), target, image error")
                        .resource("rig", "stereo_rig", "the believed rig")
                        .resource("finger", "finger", "the believed finger")
                        .param("tip_feature", std::string("fingertip"), "the fingertip's feature name")
                        .param("target_feature", std::string("object_marker"), "the target's feature name")
                        .param("target_offset_m", std::vector<double>{0, 0, 0},
                               "the point to reach, from the target feature (mapped through the believed rig)")
                        .size(3).unit("m")
                        .param("follow_target", false, "re-measure the target on every frame that sees it (a moving target); "
                               "otherwise it is measured once, on the first frame that sees it")
                        .param("timeout_s", 10.0, "not arrived within this: failure").range(0.1, 1000).unit("s")
                        .param("end_run", true, "end the run on arrival or failure (otherwise keep the tip there)");
  return declareControllerParams(c, servo);
}

}  // namespace

class Reach : public Stage {
 public:
  Reach(const Config& c, ControllerKind kind)
      : tip_(c.param<std::string>("tip_feature")), target_(c.param<std::string>("target_feature")),
        follow_(c.param<bool>("follow_target")), timeout_s_(c.param<double>("timeout_s")), end_run_(c.param<bool>("end_run")),
        rig_(c.resource<StereoRigBelief>("rig")->believedRig()), period_(1.0 / c.run().rate_hz) {
    const auto o = c.param<std::vector<double>>("target_offset_m");
    offset_ = {o[0], o[1], o[2]};
    controller_ = makeController(kind, c, rig_, c.resource<FingerBelief>("finger")->believedFinger());
  }

  void process(Frame& f) override {
    const PixelFeatures& features = f.in<PixelFeatures>("features");
    const JointState& joints = f.in<JointState>("joints");
    const double dt = period_.since(f.time_s());  // a realtime clock may drop frames
    TaskState task;
    task.phase = phase_;
    task.target_feature = target_;
    task.target_offset_m = offset_;
    JointCommand command;
    command.mode = JointCommandMode::Velocity;  // zero: hold
    if (phase_ == "wait" || (follow_ && phase_ == "reach")) {
      if (const auto seen = seenByBoth(features, target_)) {
        const auto target = offsetInImages(rig_, *seen, offset_);
        if (!target) finish(f, "failed", "the target's rays through the believed rig do not meet");
        else if (phase_ == "wait") controller_->setTarget(*target), finish(f, "reach", "");
        else controller_->setTarget(*target);
      }
    }
    if (phase_ == "reach" || phase_ == "hold") {
      const ControlStep s = controller_->step(observe(features, tip_, joints, dt));
      command = s.command;
      task.error_px = s.error_px;
      if (!s.failure.empty()) finish(f, "failed", s.failure);
      else if (s.arrived && phase_ == "reach") task.arrived = true, finish(f, end_run_ ? "done" : "hold", "");
    }
    if (phase_ != "done" && phase_ != "failed" && phase_ != "hold" && f.time_s() > timeout_s_)
      finish(f, "failed", "not arrived within the timeout");
    if (phase_ == "failed") command = JointCommand{JointCommandMode::Velocity, Eigen::Vector3d::Zero(), GripAction::None};
    task.next_phase = phase_;
    task.failure = failure_;
    f.out("command", command);
    f.out("task", task);
    if (end_run_ && (phase_ == "done" || phase_ == "failed")) f.endOfStream();
  }

  Metrics summary() const override {
    return {{"success", phase_ == "done" || phase_ == "hold" ? 1.0 : 0.0}, {"frames_to_arrive", arrived_frame_}};
  }

 private:
  void finish(Frame& f, const std::string& next, const std::string& why) {
    if (phase_ == "failed") return;
    if (next == "done" || next == "hold") arrived_frame_ = static_cast<double>(f.index());
    if (!why.empty()) f.log().warn("failed: " + why);
    phase_ = next, failure_ = why;
  }

  std::string tip_, target_;
  Eigen::Vector3d offset_;
  bool follow_;
  double timeout_s_;
  bool end_run_;
  StereoRig rig_;
  FramePeriod period_;
  std::unique_ptr<Controller> controller_;
  std::string phase_ = "wait", failure_;
  double arrived_frame_ = -1;
};

class VisualServoStage : public Reach {
 public:
  static StageContract contract() {
    return reachContract("control.visual_servo",
                         "The closed loop (SPEC §5): u = −(k_p Ĵ⁺e + k_i ∫Ĵ⁺e) on the measured image error between fingertip "
                         "and target, as joint velocities within the finger's limits. Holds while the tip is unseen; fails "
                         "after lost_timeout_s.",
                         true);
  }
  explicit VisualServoStage(const Config& c) : Reach(c, ControllerKind::VisualServo) {}
};

class ModelBasedStage : public Reach {
 public:
  static StageContract contract() {
    return reachContract("control.model_based",
                         "The open loop (SPEC §5): triangulate the target through the believed rig, IK through the believed "
                         "finger (the solution nearest the current joints), move there. An unreachable target fails, "
                         "never commanded.",
                         false);
  }
  explicit ModelBasedStage(const Config& c) : Reach(c, ControllerKind::ModelBased) {}
};

RHECS_REGISTER_STAGE(VisualServoStage);
RHECS_REGISTER_STAGE(ModelBasedStage);

}  // namespace rhecs::control
