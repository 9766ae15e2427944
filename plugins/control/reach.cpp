// control.reach: one goal, as a task (paper §9's reaching experiment): measure the target
// feature, ask the controller to bring the fingertip there, done when it says it has arrived.
// The controller is the graph's (control.visual_servo, or the model-based chain ending in
// control.model_based); its status comes back over a feedback edge.
#include "sequencer.hpp"

namespace rhecs::control {

class Reach : public Sequencer {
 public:
  static StageContract contract() {
    StageContract c("control.reach",
                    "Task: the fingertip to one feature (plus an offset), by the graph's controller. Measures the feature "
                    "once (or on every frame, follow_target), done when the controller's status says it has arrived; "
                    "fails after timeout_s or when the controller cannot go on.");
    return declarePorts(c)
        .param("target_feature", std::string("object_marker"), "the feature to reach").featureOn("features")
        .param("target_offset_m", std::vector<double>{0, 0, 0}, "the point to reach, from the target feature").size(3).unit("m")
        .param("follow_target", false, "re-measure the target on every frame that sees it (a moving target); "
               "otherwise it is measured once, on the first frame that sees it")
        .param("timeout_s", 10.0, "not arrived within this: failure").range(0.1, 1000).unit("s")
        .param("end_run", true, "end the run on arrival (otherwise hold the tip there)");
  }
  explicit Reach(const Config& c)
      : feature_(c.param<std::string>("target_feature")), follow_(c.param<bool>("follow_target")),
        offset_(vec3(c.param<std::vector<double>>("target_offset_m"))), timeout_s_(c.param<double>("timeout_s")),
        end_run_(c.param<bool>("end_run")) {}

  void process(Frame& f) override {
    if (!target_.ended()) step(f, f.in<PixelFeatures>("features"));
    emit(f, end_run_);
  }

  Metrics summary() const override {
    if (arrived_frame_ < 0) return {{"success", 0.0}};  // no frames_to_arrive: a batch's median is over arrivals
    return {{"success", 1.0}, {"frames_to_arrive", arrived_frame_}};
  }

 private:
  void step(Frame& f, const PixelFeatures& features) {
    const bool seen = seenByBoth(features, feature_).has_value();
    const ControlStatus* status = statusFor(f);
    if (target_.phase == TaskPhase::Measure && seen) {
      target_.reference_frame = f.index();
      enter(f, TaskPhase::Reach);
      aim(feature_, offset_);
    } else if (target_.phase != TaskPhase::Measure) {
      if (follow_ && seen) target_.reference_frame = f.index();  // the same goal, measured anew
      if (status && !status->failure.empty()) return fail(f, status->failure);
      if (status && status->arrived && target_.phase == TaskPhase::Reach) {
        arrived_frame_ = static_cast<double>(f.index() - 1);  // the controller arrived on the frame before it said so
        if (end_run_) enter(f, TaskPhase::Done);
        else target_.phase = TaskPhase::Hold;  // the same goal: the controller keeps the tip there
      }
    }
    if (target_.phase != TaskPhase::Hold && !target_.ended() && f.time_s() > timeout_s_)
      fail(f, formatted("not arrived within %.2f s", timeout_s_) + errorReport(status));
  }

  std::string feature_;
  bool follow_;
  Eigen::Vector3d offset_;
  double timeout_s_;
  bool end_run_;
  double arrived_frame_ = -1;
};

RHECS_REGISTER_STAGE(Reach);

}  // namespace rhecs::control
