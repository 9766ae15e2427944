// control.calibration_poses: the finger's own motions for the system calibration
// (rhecs/domain/system_calibration.hpp; paper §9). It drives the joints to one rest pose after
// another (a ramp within the limits and speeds), waits until the measured joints have settled
// on the command, then averages the joints and the fingertip's pixels over some frames and
// emits them as a FingertipObservation. It knows nothing of a simulator: it commands joints and
// reads joints and features, as with a real hand.
#include <cmath>

#include "rhecs/domain/beliefs.hpp"
#include "rhecs/domain/system_calibration.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::control {

namespace {

/// The running means of one rest: joints, and each camera's tip pixels where it saw the tip.
struct RestAverage {
  int frames = 0;
  Eigen::Vector3d joints_sum_rad = Eigen::Vector3d::Zero();
  Eigen::Vector2d pixel_sum_px[2] = {Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};
  int seen[2] = {0, 0};

  void add(const Eigen::Vector3d& joints_rad, const StereoPoint* tip) {
    ++frames, joints_sum_rad += joints_rad;
    for (int i = 0; i < 2; ++i)
      if (tip && tip->valid[i]) pixel_sum_px[i] += tip->at[i], ++seen[i];
  }
  /// A camera that saw the tip on fewer than min_seen_fraction of the frames did not see it.
  FingertipObservation observation(const std::string& pose, double min_seen_fraction) const {
    FingertipObservation o;
    o.pose = pose;
    o.joints_rad = joints_sum_rad / frames;
    for (int i = 0; i < 2; ++i)
      if (seen[i] > 0 && seen[i] >= min_seen_fraction * frames) o.pixel_px[i] = pixel_sum_px[i] / seen[i];
    return o;
  }
};

std::string joints(const Eigen::Vector3d& q) { return formatted("(%.4f, %.4f, %.4f) rad", q[0], q[1], q[2]); }

}  // namespace

class CalibrationPoses : public Stage {
 public:
  static StageContract contract() {
    return StageContract("control.calibration_poses",
                         "Task: the finger through rest poses for `rhecs calibrate system` (calibrationPoses's grid, or "
                         "poses_rad), each reached by a ramp within the limits at speed_fraction of the joints' speed; at "
                         "each, once the measured joints are within settle_tolerance_rad of the pose for settle_frames "
                         "frames, the joints and the fingertip's pixels are averaged over average_frames frames and "
                         "emitted (a pose a camera did not see: left out, unless record_unseen). Ends the run after the last "
                         "pose; fails when a pose is not recorded within pose_timeout_s of the ramp reaching it, or when "
                         "fewer than min_poses were recorded.")
        .input<JointState>("joints", "the measured joint readings")
        .input<PixelFeatures>("features", "the detected features, distorted pixels")
        .output<JointCommand>("command", "joint position targets")
        .output<FingertipObservation>("observation", "a rest pose's mean joints and tip pixels, on the frame its averaging ends")
        .resource("rig", "stereo_rig", "the believed rig: the grid keeps the poses whose tip it images in both cameras")
        .resource("finger", "finger", "the believed finger: joint limits, speeds and the grid")
        .param("poses_rad", std::vector<double>{}, "joint triplets (q1, q2, q3) to visit, in order; empty: the grid").unit("rad")
        .param("per_joint", 3, "the grid: values per joint (per_joint³ poses before the visibility cut)").range(2, 12)
        .param("margin_rad", 0.15, "the grid: distance kept from every joint limit").range(0, 1).unit("rad")
        .param("tip_feature", std::string("fingertip"), "the fingertip's feature").featureOn("features")
        .param("speed_fraction", 0.5, "the ramp's speed, as a fraction of each joint's max_speed_rad_s").range(0.01, 1)
        .param("settle_tolerance_rad", 0.002, "settled: every measured joint this close to the pose").range(1e-6, 0.2).unit("rad")
        .param("settle_frames", 10, "settled: that many frames in a row").range(1, 10000)
        .param("average_frames", 10, "frames averaged at each rest").range(1, 10000)
        .param("min_seen_fraction", 0.8, "a camera that saw the tip on fewer of the averaged frames records no pixel").range(0, 1)
        .param("min_poses", 8, "fewer poses recorded (seen by both cameras) at the end: failure (calibrateSystem's "
               "minimum)").range(1, 10000)
        .param("record_unseen", false, "emit a pose a camera did not see, with no pixel for that camera (the calibration "
               "refuses it by name); otherwise it is left out, with a warning")
        .param("pose_timeout_s", 5.0, "a pose not settled and averaged within this of the ramp reaching it: failure").range(0.1, 1000).unit("s");
  }
  explicit CalibrationPoses(const Config& c)
      : finger_(c.resource<FingerBelief>("finger")->believedFinger()), tip_(c.param<std::string>("tip_feature")),
        speed_fraction_(c.param<double>("speed_fraction")), tolerance_rad_(c.param<double>("settle_tolerance_rad")),
        settle_frames_(c.param<int>("settle_frames")), average_frames_(c.param<int>("average_frames")),
        min_seen_fraction_(c.param<double>("min_seen_fraction")), min_poses_(static_cast<std::size_t>(c.param<int>("min_poses"))),
        record_unseen_(c.param<bool>("record_unseen")),
        timeout_s_(c.param<double>("pose_timeout_s")) {
    poses_ = posesOf(c);
    c.log().info(formatted("%zu rest poses", poses_.size()));
  }

  void process(Frame& f) override {
    const Eigen::Vector3d& q = f.in<JointState>("joints").position_rad;
    if (!setpoint_) setpoint_ = q;
    if (next_ < poses_.size()) step(f, q);
    f.out("command", JointCommand{JointCommandMode::Position, *setpoint_, GripAction::None});
    last_time_s_ = f.time_s();
  }
  void close() override {
    if (next_ < poses_.size() && failure_.empty())
      throw TaskFailure(formatted("the run ended at pose %zu of %zu, before the last was recorded", next_ + 1, poses_.size()));
  }
  Metrics summary() const override {
    return {{"poses", static_cast<double>(poses_.size())},
            {"poses_recorded", static_cast<double>(recorded_)},
            {"poses_unseen", static_cast<double>(unseen_)},  // left out, or recorded with record_unseen
            {"success", next_ == poses_.size() && failure_.empty() ? 1.0 : 0.0}};
  }

 private:
  std::vector<Eigen::Vector3d> posesOf(const Config& c) const {
    const auto list = c.param<std::vector<double>>("poses_rad");
    if (list.size() % 3 != 0)
      throw ConfigError("poses_rad needs whole (q1, q2, q3) triplets, got " + std::to_string(list.size()) + " numbers");
    std::vector<Eigen::Vector3d> poses;
    for (std::size_t i = 0; i < list.size(); i += 3) {
      poses.emplace_back(list[i], list[i + 1], list[i + 2]);
      if (!finger_.limits().contains(poses.back()))
        throw ConfigError(formatted("poses_rad: pose %zu ", i / 3 + 1) + joints(poses.back()) + " is outside the finger's joint limits");
    }
    if (poses.empty())
      poses = calibrationPoses(finger_, c.resource<StereoRigBelief>("rig")->believedRig(), c.param<int>("per_joint"),
                               c.param<double>("margin_rad"));
    if (poses.empty()) throw ConfigError("no rest poses: poses_rad is empty and the grid left none in front of both cameras");
    return poses;
  }

  /// Moves the setpoint towards the pose, then waits for the joints to settle, then averages.
  void step(Frame& f, const Eigen::Vector3d& q) {
    const Eigen::Vector3d& goal = poses_[next_];
    const double dt_s = last_time_s_ ? f.time_s() - *last_time_s_ : 0.0;
    const Eigen::Vector3d max_step = finger_.limits().max_speed_rad_s * speed_fraction_ * dt_s;
    for (int k = 0; k < 3; ++k) {
      const double d = goal[k] - (*setpoint_)[k];
      (*setpoint_)[k] = std::abs(d) <= max_step[k] ? goal[k] : (*setpoint_)[k] + std::copysign(max_step[k], d);
    }
    setpoint_ = finger_.limits().clamp(*setpoint_);  // the ramp from the first reading, which may lie outside
    const bool at_goal = *setpoint_ == goal;
    const bool settled_now = at_goal && (q - goal).cwiseAbs().maxCoeff() <= tolerance_rad_;
    if (!settled_now) {
      if (average_.frames > 0) f.log().warn(poseName(next_) + ": the joints left the tolerance while averaging; settling again");
      settled_frames_ = 0, average_ = {};
    } else if (++settled_frames_ > settle_frames_) {
      const PixelFeatures& features = f.in<PixelFeatures>("features");
      average_.add(q, features.find(tip_));
      if (average_.frames == average_frames_) return record(f);
    }
    if (!at_goal) reached_s_.reset();
    else if (!reached_s_) reached_s_ = f.time_s();
    if (reached_s_ && f.time_s() - *reached_s_ > timeout_s_)
      fail(f, poseName(next_) + " " + joints(goal) +
                  formatted(" not recorded within %.2f s of the command reaching it: the joints read ", timeout_s_) + joints(q) +
                  formatted(", tolerance %.4f rad", tolerance_rad_));
  }
  void record(Frame& f) {
    FingertipObservation o = average_.observation(poseName(next_), min_seen_fraction_);
    for (int i = 0; i < 2; ++i)
      if (!o.pixel_px[i]) f.log().warn(o.pose + formatted(": camera %d saw the %s on %d of %d frames: no pixel recorded", i + 1,
                                                           tip_.c_str(), average_.seen[i], average_.frames));
    const bool unseen = !o.pixel_px[0] || !o.pixel_px[1];
    unseen_ += unseen;
    if (!unseen || record_unseen_) {
      ++recorded_;
      f.log().info(o.pose + " recorded at " + joints(o.joints_rad));
      f.out("observation", std::move(o));
    } else {
      f.log().warn(o.pose + " left out: a camera did not see the " + tip_);
    }
    average_ = {}, settled_frames_ = 0, reached_s_.reset();
    if (++next_ < poses_.size()) return;
    if (recorded_ < min_poses_)
      return fail(f, formatted("%zu of the %zu poses recorded (the others unseen), fewer than min_poses %zu", recorded_,
                               poses_.size(), min_poses_));
    f.endOfStream();
  }
  void fail(Frame& f, const std::string& why) {
    failure_ = why;
    setpoint_ = f.in<JointState>("joints").position_rad;  // hold where it is
    f.failTask(why);
  }
  static std::string poseName(std::size_t i) { return formatted("p%02zu", i + 1); }

  FingerKinematics finger_;
  std::string tip_;
  double speed_fraction_, tolerance_rad_;
  int settle_frames_, average_frames_;
  double min_seen_fraction_;
  std::size_t min_poses_;
  bool record_unseen_;
  double timeout_s_;
  std::vector<Eigen::Vector3d> poses_;
  std::size_t next_ = 0, recorded_ = 0, unseen_ = 0;
  std::optional<Eigen::Vector3d> setpoint_;
  std::optional<double> last_time_s_;
  std::optional<double> reached_s_;  ///< when the ramp reached the current pose
  int settled_frames_ = 0;
  RestAverage average_;
  std::string failure_;
};

RHECS_REGISTER_STAGE(CalibrationPoses);

}  // namespace rhecs::control
