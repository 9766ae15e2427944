#pragma once
// Domain packet types shared by the plugins: images, joint states and commands, ground truth.
#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "rhecs/engine/packet.hpp"

namespace rhecs {

/// An 8-bit image, grey (1 channel) or BGR (3 channels), rows contiguous. Plugins wrap it in a
/// cv::Mat header without copying, and back, with plugins/common/image_mat.hpp; core itself does
/// not depend on OpenCV.
struct Image {
  int width = 0, height = 0, channels = 1;
  std::vector<std::uint8_t> pixels;  ///< height * width * channels bytes, row-major
  /// When the image was captured, on its source's clock (s): the backend's time stamp where it
  /// gives one, else monotonic time at grab; a recording's on playback; the frame time in simulation.
  double stamp_s = 0;

  Image() = default;
  Image(int w, int h, int c, std::uint8_t fill = 0)
      : width(w), height(h), channels(c), pixels(static_cast<std::size_t>(w) * h * c, fill) {}
  std::uint8_t* row(int y) { return pixels.data() + static_cast<std::size_t>(y) * width * channels; }
  const std::uint8_t* row(int y) const { return pixels.data() + static_cast<std::size_t>(y) * width * channels; }
  std::uint8_t& at(int x, int y, int c = 0) { return row(y)[x * channels + c]; }
  std::uint8_t at(int x, int y, int c = 0) const { return row(y)[x * channels + c]; }
};

/// The two views of one frame: index 0 is camera 1 (left), 1 is camera 2 (right).
struct StereoImages {
  Image view[2];
};

/// The paper's three finger joints (paper §4; domain/README.md §1.1): θ1 about the vertical, θ2 lift of the first link,
/// θ3 absolute angle of the last link from the horizontal.
struct JointState {
  Eigen::Vector3d position_rad = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity_rad_s = Eigen::Vector3d::Zero();
  bool grasping = false;  ///< an object is attached to the fingertip
};

/// The true joint state (simulation): the same fields, on the ground-truth side channel.
struct TrueJointState : JointState {};

/// Pan and tilt targets for the two camera heads.
struct PanTiltCommand {
  double pan_rad[2] = {0, 0};
  double tilt_rad[2] = {0, 0};
};

enum class JointCommandMode { Position, Velocity };
enum class GripAction { None, Grasp, Release };

struct JointCommand {
  JointCommandMode mode = JointCommandMode::Position;
  Eigen::Vector3d value = Eigen::Vector3d::Zero();  ///< rad (Position) or rad/s (Velocity)
  GripAction grip = GripAction::None;
};

/// A named point as seen by the two cameras. `Space` tags the coordinates: distorted pixels
/// (PixelFeatures) or undistorted sensor-plane metres (SensorFeatures), so that the graph
/// cannot connect one where the other is meant.
struct StereoPoint {
  std::string name;
  Eigen::Vector2d at[2] = {Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};
  bool valid[2] = {false, false};
  double quality[2] = {0, 0};  ///< the detector's own measure (e.g. area in px, fit residual)
  bool bothValid() const { return valid[0] && valid[1]; }
};
template <class Space>
struct StereoPoints {
  std::vector<StereoPoint> points;
  const StereoPoint* find(const std::string& name) const {
    for (const auto& p : points)
      if (p.name == name) return &p;
    return nullptr;
  }
};
struct PixelSpace;
struct SensorSpace;
using PixelFeatures = StereoPoints<PixelSpace>;    ///< distorted image pixels
using SensorFeatures = StereoPoints<SensorSpace>;  ///< undistorted sensor coordinates (Xu, Yu), m

/// Triangulated points, world coordinates.
struct WorldPoint {
  std::string name;
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  bool valid = false;
  double quality = 0;  ///< the method's own measure (ray gap in m, correction in px, ...)
};
struct WorldPoints {
  std::vector<WorldPoint> points;
  const WorldPoint* find(const std::string& name) const {
    for (const auto& p : points)
      if (p.name == name) return &p;
    return nullptr;
  }
};

/// Where a named feature truly is: the simulator's side channel, for evaluation stages only.
struct FeatureTruth {
  std::string name;
  Eigen::Vector3d world_m = Eigen::Vector3d::Zero();
  Eigen::Vector2d pixel[2] = {Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};  ///< distorted pixels, per camera
  bool visible[2] = {false, false};  ///< inside the image and not occluded
};

struct GroundTruth {
  double time_s = 0;
  Eigen::Vector3d joints_rad = Eigen::Vector3d::Zero();  ///< the true joint angles
  std::vector<FeatureTruth> features;
  const FeatureTruth* find(const std::string& name) const {
    for (const auto& f : features)
      if (f.name == name) return &f;
    return nullptr;
  }
};

/// The phases of a task. control.pick_place goes Measure, Approach … Retreat, Done; control.reach
/// goes Measure, Reach, then Done (or Hold, keeping the tip there); either may end Failed.
enum class TaskPhase { Measure, Approach, Reach, Grasp, Lift, Carry, Place, Release, Retreat, Hold, Done, Failed };
inline constexpr std::string_view kTaskPhaseNames[] = {"measure", "approach", "reach",   "grasp", "lift", "carry",
                                                       "place",   "release",  "retreat", "hold",  "done", "failed"};
inline std::string_view toString(TaskPhase p) { return kTaskPhaseNames[static_cast<int>(p)]; }

/// Where the task will put the object: the object feature at `offset_m` (world) from the pad
/// feature, as they truly are at the end (for evaluation). The task reaches it either as an
/// offset from the pad as measured, mapped through the believed models, or, when `taught_px` is
/// given, at the object feature's image coordinates taught by showing it there (domain/README.md
/// §5.6): the cameras' own view of the place point, which no calibration error moves.
struct PlaceGoal {
  std::string object_feature, pad_feature;
  Eigen::Vector3d offset_m = Eigen::Vector3d::Zero();
  std::optional<Eigen::Vector4d> taught_px;  ///< the object feature's distorted pixels (u1, v1, u2, v2) at the place point
};

/// What a task asks of the controller on this frame (domain/README.md §5.6: goals are what the
/// cameras saw, image coordinates). The goal is the point `offset_m` from a point seen in both
/// images, either
///   * `feature` as it was measured on frame `reference_frame`: a controller keeps that frame's
///     measurement (its own input: image features for the visual servo, triangulated points for
///     the model-based chain), or
///   * the image coordinates `image_px`, given whole (a taught place): no measurement is kept;
/// and the controller maps the offset through its believed models. No goal: hold still.
struct Target {
  TaskPhase phase = TaskPhase::Measure;
  std::uint64_t phase_entered_frame = 0;
  std::uint64_t id = 0;  ///< one per goal: a controller starts afresh (integral, arrival test) when it changes
  std::string feature;   ///< the feature the goal is defined from; empty: the goal is `image_px`, or none
  std::optional<Eigen::Vector4d> image_px;             ///< the goal's point as seen, distorted pixels (u1, v1, u2, v2)
  Eigen::Vector3d offset_m = Eigen::Vector3d::Zero();  ///< the goal from that point, in the finger's base frame (its z up the θ1 axis: the table's); the controllers turn it by the believed base rotation
  std::uint64_t reference_frame = 0;                   ///< the frame whose measurement of `feature` fixes the goal
  GripAction grip = GripAction::None;                  ///< passed on with the command
  std::optional<PlaceGoal> place;                      ///< pick and place: where the object goes
  bool hasGoal() const { return !feature.empty() || image_px.has_value(); }
  bool ended() const { return phase == TaskPhase::Done || phase == TaskPhase::Failed; }
};

/// A controller's image error over its last frames (each figure the largest over the four
/// coordinates), so that a phase that times out can say whether the tip was stuck away from the
/// goal, hunting about it, or still on its way.
struct RecentError {
  int frames = 0;                                                 ///< 0: no figures (a model-based controller)
  double mean_px = std::numeric_limits<double>::quiet_NaN();      ///< the mean
  double amplitude_px = std::numeric_limits<double>::quiet_NaN(); ///< half the peak-to-peak
  double drift_px = std::numeric_limits<double>::quiet_NaN();     ///< the newer half's mean less the older half's
  int swings = 0;  ///< how often the coordinate of the largest amplitude went from its lower to its upper quarter or back
};

/// What a controller says about the target it was given on the same frame; the task reads it on
/// the next frame, over a feedback edge (`status: control.status@prev`).
struct ControlStatus {
  std::uint64_t target_id = 0;  ///< the Target::id this is about
  bool arrived = false;         ///< at the goal, by the controller's own test
  double error_px = std::numeric_limits<double>::quiet_NaN();  ///< visual servo: the image error the hand can act on
  RecentError recent;           ///< visual servo: that error over its last frames
  std::optional<Eigen::Vector4d> goal_px;  ///< visual servo: the goal it drives the tip to, distorted pixels (u1, v1, u2, v2)
  std::string failure;          ///< non-empty: the goal cannot be reached (unreachable, the tip lost), and why
};

/// Where the target's goal truly is now: its feature's true position plus the offset; for image
/// coordinates of the place goal, where the object feature truly is at the place point (the pad's
/// true position plus the place offset) plus the offset; none when there is no goal or the truth
/// has no such feature.
inline std::optional<Eigen::Vector3d> trueTarget(const GroundTruth& truth, const Target& target) {
  if (!target.hasGoal()) return std::nullopt;
  if (target.feature.empty()) {
    if (!target.place || !target.place->taught_px) return std::nullopt;
    const FeatureTruth* pad = truth.find(target.place->pad_feature);
    if (!pad) return std::nullopt;
    return Eigen::Vector3d(pad->world_m + target.place->offset_m + target.offset_m);
  }
  const FeatureTruth* f = truth.find(target.feature);
  if (!f) return std::nullopt;
  return Eigen::Vector3d(f->world_m + target.offset_m);
}

/// A rest pose of the system calibration (defined in rhecs/domain/system_calibration.hpp): what
/// control.calibration_poses emits, io.pose_log writes.
struct FingertipObservation;

}  // namespace rhecs

RHECS_PACKET_TYPE(rhecs::FingertipObservation, "fingertip_observation");
RHECS_PACKET_TYPE(rhecs::Target, "target");
RHECS_PACKET_TYPE(rhecs::ControlStatus, "control_status");
RHECS_PACKET_TYPE(rhecs::Image, "image");
RHECS_PACKET_TYPE(rhecs::StereoImages, "stereo_images");
RHECS_PACKET_TYPE(rhecs::JointState, "joint_state");
RHECS_PACKET_TYPE(rhecs::JointCommand, "joint_command");
RHECS_PACKET_TYPE(rhecs::PanTiltCommand, "pan_tilt_command");
RHECS_PACKET_TYPE(rhecs::PixelFeatures, "features.pixels");
RHECS_PACKET_TYPE(rhecs::SensorFeatures, "features.sensor");
RHECS_PACKET_TYPE(rhecs::WorldPoints, "points.world");
RHECS_PACKET_TYPE(rhecs::TrueJointState, "truth.joint_state");
// Type names starting "truth." may only feed stages that declare .evaluation().
RHECS_PACKET_TYPE(rhecs::GroundTruth, "truth.ground_truth");
