// control.pick_place: the paper's task (paper §3, §9; domain/README.md §5.6), as a sequencer. The
// object's and the pad's image positions are measured on the first frame that sees both; the
// task then asks the controller, phase by phase, for goals defined from that measurement: above
// the object, onto it, grasp, up, above the pad, down, release, up. Each goal is a measured
// feature plus, where the phase needs it, a short 3-D offset the controller maps through its
// believed models. A phase ends when the controller says it has arrived (its status, fed back).
// The place point is either an offset from the pad as measured (place_offset_m, through the
// believed rig), or taught (place_px, place_file): the object's marker as the cameras saw it
// when the box stood there, so that the place needs no calibrated model (paper §3).
#include "rhecs/domain/taught_place.hpp"
#include "sequencer.hpp"

namespace rhecs::control {

class PickPlace : public Sequencer {
 public:
  static StageContract contract() {
    StageContract c("control.pick_place",
                    "Task sequencer: measures the object and pad in both images, then asks the controller for approach, "
                    "reach, grasp, lift, carry, place, release, retreat, each phase ending when the controller's status "
                    "(fed back) says it has arrived. Ends the run when done; a failure (a phase timed out, the controller "
                    "cannot go on) fails the run with its reason.");
    return declarePorts(c)
        .input<JointState>("joints", "measured joint readings (whether the object is held)")
        .param("object_feature", std::string("object_marker"), "the object's feature").featureOn("features")
        .param("pad_feature", std::string("pad"), "the place pad's feature").featureOn("features")
        .param("grasp_offset_m", std::vector<double>{0.006, 0, 0},
               "the tip's grasp point from the object feature (the ball's radius in front of the box's marked face)")
        .size(3).unit("m")
        .param("place_offset_m", std::vector<double>{0.01, 0, 0.01},
               "where the object feature should come to rest, from the pad feature (the marker on the box's face, "
               "from the centre of its base); travels in the target, for evaluation. Without a taught place the task "
               "aims there through the believed rig; with one, it is where the box stood when the place was taught")
        .size(3).unit("m")
        .param("place_px", std::vector<double>{},
               "the taught place: the object feature's distorted pixels (u1, v1, u2, v2) with the box at the place "
               "point; the carry, place and retreat goals are then these pixels (plus the grasp and clearance offsets "
               "through the believed rig). Empty: none (place_file, or place_offset_m from the pad as measured)")
        .sizeOrEmpty(4).range(0, 10000).unit("px")
        .param("place_file", std::string(),
               "the taught place as a file written by control.teach_place (pipelines/sim_teach_place.yaml); "
               "empty: none. Not with place_px")
        .param("clearance_m", 0.03, "height of the approach, lift, carry and retreat points above the grasp and place points")
        .range(0, 0.2).unit("m")
        .param("phase_timeout_s", 6.0, "a phase not done within this fails the task").range(0.1, 1000).unit("s")
        .param("end_run", true, "end the run when the task is done");
  }

  explicit PickPlace(const Config& c)
      : grasp_(vec3(c.param<std::vector<double>>("grasp_offset_m"))), up_(0, 0, c.param<double>("clearance_m")),
        timeout_s_(c.param<double>("phase_timeout_s")), end_run_(c.param<bool>("end_run")) {
    target_.place = PlaceGoal{c.param<std::string>("object_feature"), c.param<std::string>("pad_feature"),
                              vec3(c.param<std::vector<double>>("place_offset_m")), taughtPlace(c)};
    if (target_.place->taught_px)
      c.log().info(formatted("taught place: (%.3f, %.3f) (%.3f, %.3f) px", (*target_.place->taught_px)[0],
                             (*target_.place->taught_px)[1], (*target_.place->taught_px)[2], (*target_.place->taught_px)[3]));
  }

  void process(Frame& f) override {
    last_frame_ = f.index();
    if (!target_.ended()) step(f, f.in<PixelFeatures>("features"), f.in<JointState>("joints"));
    emit(f, end_run_);
  }

  Metrics summary() const override {
    const TaskPhase reached = target_.phase == TaskPhase::Failed ? failed_in_ : target_.phase;
    return {{"success", target_.phase == TaskPhase::Done ? 1.0 : 0.0},
            {"phases_done", static_cast<double>(std::min(static_cast<int>(reached), static_cast<int>(TaskPhase::Retreat) + 1))},
            {"frames", static_cast<double>(last_frame_ + 1)}};
  }

 private:
  void step(Frame& f, const PixelFeatures& features, const JointState& joints) {
    const ControlStatus* status = statusFor(f);
    const PlaceGoal& place = *target_.place;
    if (target_.phase != TaskPhase::Measure && sinceEntered(f) > timeout_s_)
      return fail(f, "phase " + std::string(toString(target_.phase)) + formatted(" did not finish within %.2f s", timeout_s_) +
                         errorReport(status));
    switch (target_.phase) {
      case TaskPhase::Measure:
        if (seen(features, place.object_feature) && (place.taught_px || seen(features, place.pad_feature))) {
          target_.reference_frame = f.index();  // every goal is defined by what was seen now
          enter(f, TaskPhase::Approach);
        } else if (f.time_s() > timeout_s_) {
          fail(f, "the " + (seen(features, place.object_feature) ? place.pad_feature : place.object_feature) +
                      " feature was not seen by both cameras");
        }
        break;
      case TaskPhase::Grasp:
        if (joints.grasping) enter(f, TaskPhase::Lift);
        break;
      case TaskPhase::Release:
        if (!joints.grasping) enter(f, TaskPhase::Retreat);
        break;
      default:
        if (status && !status->failure.empty()) fail(f, status->failure);
        else if (status && status->arrived) enter(f, static_cast<TaskPhase>(static_cast<int>(target_.phase) + 1));
    }
  }

  /// A phase begins: its goal (from the measured features) or its grip.
  void enter(Frame& f, TaskPhase next) {
    if (next == TaskPhase::Hold) next = TaskPhase::Done;  // after the retreat
    Sequencer::enter(f, next);
    const PlaceGoal& place = *target_.place;
    // The tip holds the object feature at grasp_offset: it puts it at place_offset by going there.
    // Taught: the tip goes where it was on the object, from the object feature at the place.
    const Eigen::Vector3d at_pad = place.offset_m + grasp_;
    const auto placeAim = [&](const Eigen::Vector3d& from_place_m) {
      if (place.taught_px) aimAt(*place.taught_px, grasp_ + from_place_m);
      else aim(place.pad_feature, at_pad + from_place_m);
    };
    switch (next) {
      case TaskPhase::Approach: return aim(place.object_feature, grasp_ + up_);
      case TaskPhase::Reach: return aim(place.object_feature, grasp_);
      case TaskPhase::Grasp: target_.grip = GripAction::Grasp; return;
      case TaskPhase::Lift: return aim(place.object_feature, grasp_ + up_);
      case TaskPhase::Carry: return placeAim(up_);
      case TaskPhase::Place: return placeAim(Eigen::Vector3d::Zero());
      case TaskPhase::Release: target_.grip = GripAction::Release; return;
      case TaskPhase::Retreat: return placeAim(up_);
      default: return;
    }
  }

  /// The taught place, from place_px or place_file (not both; the file's feature must be the
  /// object's); none when neither is given.
  static std::optional<Eigen::Vector4d> taughtPlace(const Config& c) {
    const auto px = c.param<std::vector<double>>("place_px");
    const std::string file = c.param<std::string>("place_file");
    if (!px.empty() && !file.empty()) throw ConfigError("give place_px or place_file, not both");
    if (!px.empty()) return Eigen::Vector4d(px[0], px[1], px[2], px[3]);
    if (file.empty()) return std::nullopt;
    const TaughtPlace t = loadTaughtPlace(file);
    if (t.feature != c.param<std::string>("object_feature"))
      throw ConfigError(file + ": the place was taught with the '" + t.feature + "' feature, the task's object_feature is '" +
                        c.param<std::string>("object_feature") + "'");
    return t.pixel_px;
  }
  static bool seen(const PixelFeatures& f, const std::string& name) { return seenByBoth(f, name).has_value(); }

  Eigen::Vector3d grasp_, up_;
  double timeout_s_;
  bool end_run_;
  std::uint64_t last_frame_ = 0;
};

RHECS_REGISTER_STAGE(PickPlace);
RHECS_PLUGIN(control) {}

}  // namespace rhecs::control
