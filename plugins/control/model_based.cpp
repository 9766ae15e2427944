// control.model_based: the open loop's last step (paper §3, §5; domain/README.md §5.2). The
// graph before it is the model-based chain: features → geometry.undistort →
// geometry.triangulate_* → here, so that the triangulation the task uses is the graph's. The
// goal is the target's feature as triangulated on the target's reference frame, plus its
// offset; the believed finger's IK gives the joints, commanded as position targets. An
// unreachable goal is reported on `status` and never commanded. A goal given as image
// coordinates (a taught place) it refuses: it has no rig of its own to triangulate them.
#include "controllers.hpp"
#include "rhecs/domain/beliefs.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::control {

class ModelBasedStage : public Stage {
 public:
  static StageContract contract() {
    StageContract c = StageContract("control.model_based",
                         "Controller, the open loop: the goal point (the target's feature triangulated on its reference "
                         "frame, plus its offset) through the believed finger's IK (the solution within limits nearest the "
                         "joints), commanded as joint targets; arrived when the joints have settled. Unreachable: fails, "
                         "never commanded.");
    declareControllerPorts<WorldPoints>(c, "points", "triangulated features (geometry.triangulate_*)",
                                        "joint position targets (the current joints when holding), and the target's grip")
        .resource("finger", "finger", "the believed finger (IK, limits)");
    return declareArrivalParams(c);
  }
  explicit ModelBasedStage(const Config& c)
      : model_(c.resource<FingerBelief>("finger")->believedFinger(), arrivalTest(c, false)),
        base_rotation_(c.resource<FingerBelief>("finger")->believedFinger().geometry().baseRotation()) {}

  void process(Frame& f) override {
    const Target& target = f.in<Target>("target");
    refuseImageGoals(target);
    const Eigen::Vector3d& joints = f.in<JointState>("joints").position_rad;
    const WorldPoints* reference = reference_.update(target, f.index(), f.packet("points"));
    ControlStep s;
    s.command.mode = JointCommandMode::Position;
    s.command.value = joints;  // hold
    if (target.hasGoal()) {
      if (const std::string why = aim(target, reference, joints); !why.empty()) s.failure = why;
      else s = model_.step(joints), commanded_ += s.failure.empty();
    }
    if (target.ended()) s.command = JointCommand{JointCommandMode::Position, joints, GripAction::None};
    s.command.grip = target.grip;
    f.out("command", s.command);
    f.out("status", statusOf(s, target));
  }

  Metrics summary() const override { return {{"frames_commanded", static_cast<double>(commanded_)}}; }

 private:
  /// The triangulation is the graph's, upstream: this stage has no rig to triangulate image
  /// coordinates with, and refuses a task that gives them, on its first frame.
  static void refuseImageGoals(const Target& t) {
    if (t.image_px || (t.place && t.place->taught_px))
      throw std::runtime_error("the task gives its place goal as image coordinates (a taught place: control.pick_place "
                               "place_px or place_file), which control.model_based cannot triangulate (its points come "
                               "triangulated from the graph): use control.visual_servo, or the place offset from the pad");
  }
  /// Solves a goal once: a new target, or the same one measured anew (a moving target). Returns
  /// why it cannot be reached, or "".
  std::string aim(const Target& t, const WorldPoints* reference, const Eigen::Vector3d& joints) {
    if (t.id != goal_id_ || t.reference_frame != goal_frame_)
      goal_id_ = t.id, goal_frame_ = t.reference_frame, goal_failure_ = solve(t, reference, joints);
    return goal_failure_;
  }
  std::string solve(const Target& t, const WorldPoints* reference, const Eigen::Vector3d& joints) {
    if (!reference) return "no points of the target's reference frame " + std::to_string(t.reference_frame);
    const WorldPoint* p = reference->find(t.feature);
    if (!p || !p->valid) return "the " + t.feature + " feature was not triangulated on frame " + std::to_string(t.reference_frame);
    return model_.setGoal(p->position_m + base_rotation_ * t.offset_m, joints) ? "" : model_.failure();
  }

  ModelBased model_;
  Eigen::Matrix3d base_rotation_;  // a target's offset is in the finger's base frame (the table's)
  ReferenceMeasurement<WorldPoints> reference_;
  std::optional<std::uint64_t> goal_id_, goal_frame_;
  std::string goal_failure_;
  std::uint64_t commanded_ = 0;
};

RHECS_REGISTER_STAGE(ModelBasedStage);

}  // namespace rhecs::control
