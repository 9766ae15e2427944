#pragma once
// What the task stages (control.pick_place, control.reach) share: the Target they emit each
// frame, its phase, and the controller's word on it, which comes back over a feedback edge
// (`status: control.status@prev`). A task owns no controller: the graph's controller stage does
// what the target asks, so that swapping the controller (or the model-based chain's
// triangulation) in the pipeline changes what the task runs.
#include "controllers.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::control {

/// A size-3 list parameter as a vector (the contract checks the size).
inline Eigen::Vector3d vec3(const std::vector<double>& v) { return {v[0], v[1], v[2]}; }

class Sequencer : public Stage {
 public:
  /// The ports every task has.
  static StageContract& declarePorts(StageContract& c) {
    return c.input<PixelFeatures>("features", "the features the goals are measured from, distorted pixels")
        .optionalInput<ControlStatus>("status", "the controller's status of the previous frame (connect as control.status@prev)")
        .output<Target>("target", "what the controller is to do this frame: goal, grip, phase");
  }

  /// A run that ends (run.frames, the source's end) before the task is done did not do what it
  /// was asked: it ends as a failed task.
  void close() override {
    if (!target_.ended() && target_.phase != TaskPhase::Hold)
      throw TaskFailure("the run ended in phase " + std::string(toString(target_.phase)) + ", before the task was done");
  }

 protected:
  /// The controller's status of the previous frame, when it is about the current target.
  const ControlStatus* statusFor(const Frame& f) const {
    const ControlStatus* s = f.tryIn<ControlStatus>("status");
    return s && s->target_id == target_.id ? s : nullptr;
  }
  /// A new phase: a new target id, and no goal or grip until the task sets one.
  void enter(Frame& f, TaskPhase next) {
    f.log().info(std::string(toString(target_.phase)) + " -> " + std::string(toString(next)));
    target_.phase = next, target_.phase_entered_frame = f.index(), target_.id = next_id_++;
    target_.feature.clear(), target_.image_px.reset(), target_.offset_m.setZero(), target_.grip = GripAction::None;
    entered_s_ = f.time_s();
  }
  /// The goal: `offset_m` from `feature` as measured on the reference frame.
  void aim(const std::string& feature, const Eigen::Vector3d& offset_m) { target_.feature = feature, target_.offset_m = offset_m; }
  /// The goal: `offset_m` from the point seen at these image coordinates (taught).
  void aimAt(const Eigen::Vector4d& image_px, const Eigen::Vector3d& offset_m) { target_.image_px = image_px, target_.offset_m = offset_m; }
  void fail(Frame& f, const std::string& why) {
    if (target_.phase == TaskPhase::Failed) return;
    f.log().warn(std::string(toString(target_.phase)) + " failed: " + why);
    failed_in_ = target_.phase, failure_ = why;
    target_.phase = TaskPhase::Failed, target_.id = next_id_++;
    target_.feature.clear(), target_.image_px.reset(), target_.grip = GripAction::None;
  }
  /// The frame's target; the run ends when the task has failed (exit 1, with the reason), or is
  /// done and `end_run`.
  void emit(Frame& f, bool end_run) {
    f.out("target", target_);
    if (target_.phase == TaskPhase::Failed) f.failTask(failure_);
    else if (target_.phase == TaskPhase::Done && end_run) f.endOfStream();
  }
  double sinceEntered(const Frame& f) const { return f.time_s() - entered_s_; }
  /// Why a goal was not reached, by the controller's figures of its recent error (visual servo;
  /// "" when it gives none): stuck away from the goal, hunting about it, or still on its way.
  static std::string errorReport(const ControlStatus* s) {
    if (!s || s->recent.frames <= 0 || std::isnan(s->recent.mean_px)) return "";
    const RecentError& r = s->recent;
    // Stuck: it jitters by a small part of its distance from the goal. Oscillating: it swings
    // back and forth (a ramp or a decay swings once).
    const std::string how = r.amplitude_px <= 0.1 * r.mean_px ? formatted("not moving (±%.3f px)", r.amplitude_px)
                            : r.swings >= 2 ? formatted("oscillating ±%.3f px (%d swings)", r.amplitude_px, r.swings)
                                            : formatted("still moving (%.3f px in that time)", r.drift_px);
    return formatted(": mean image error %.3f px over the last %d frames, ", r.mean_px, r.frames) + how;
  }

  Target target_;
  std::string failure_;
  TaskPhase failed_in_ = TaskPhase::Measure;

 private:
  std::uint64_t next_id_ = 1;
  double entered_s_ = 0;
};

}  // namespace rhecs::control
