#pragma once
// System calibration from the finger's own motions (paper §9: "tracking the robot through a
// series of known motions and performing optimization to determine the system calibration
// parameters relative to robot base coordinates"; domain/README.md §8.2), as pure functions.
//
// The data: N rest poses, each with the joint readings q_i and the fingertip's distorted pixels
// in both cameras. The solve: minimise Σ_i Σ_cam ‖π_cam(FK(q_i; base, δ, l)) − p_i,cam‖² by
// Levenberg–Marquardt (least_squares.hpp), π_cam = CameraModel::projectPoint of the believed
// rig, FK = FingerKinematics::forward with the base pose, the joint offsets δ and, optionally,
// the link lengths l; optionally also the right camera's pose relative to the left (the left
// camera fixes the world frame: moving both would leave the solve with a free rigid motion).
//
// The parameters, in this order (ParameterEstimate::name):
//   base_x_m base_y_m base_z_m         FingerGeometry::base_m
//   base_rx_rad base_ry_rad            the x, y components of FingerGeometry::base_rotation_rad (the θ1 axis's tilt)
//   joint_offset_1_rad .. _3_rad       FingerGeometry::joint_offset_rad
//   l2_m l3_m l4_m                     refine_links
//   right_rx_rad right_ry_rad right_rz_rad right_tx_m right_ty_m right_tz_m
//                                      refine_extrinsics: x_c2 = R_rel x_c1 + t_rel, R_rel = exp(right_r)
//   focal_1_m centre_x_1_px centre_y_1_px focal_2_m centre_x_2_px centre_y_2_px
//                                      refine_intrinsics (camera 1 is the left)
// The gauge (what the fingertip cannot tell apart, held at its starting value): base_rz_rad, a
// rotation about the θ1 axis, is the same motion as joint_offset_1_rad; l1_m moves the tip along
// that axis as the base position does. With refine_links and refine_extrinsics both, nothing fixes
// the scale (the links against the baseline): such a solve is refused as Degenerate.
#include <Eigen/Core>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "rhecs/domain/finger_kinematics.hpp"
#include "rhecs/domain/stereo_rig.hpp"

namespace rhecs {

/// Why a system calibration was refused (as TsaiErrorCode).
enum class SystemCalibrationErrorCode {
  InvalidInput,   ///< a non-finite reading or pixel, an empty or duplicate pose name, bad options
  TooFewPoses,    ///< fewer poses than the parameters need (and never fewer than options.min_poses)
  Unseen,         ///< a pose whose fingertip a camera did not see (the message names the pose and camera)
  Degenerate,     ///< the poses do not constrain a parameter (the message names it)
  NoConvergence,  ///< the optimiser ran out of iterations, or of poses in front of the cameras
};
const char* toString(SystemCalibrationErrorCode code);

class SystemCalibrationError : public std::runtime_error {
 public:
  SystemCalibrationError(SystemCalibrationErrorCode code, const std::string& message);
  SystemCalibrationErrorCode code() const noexcept { return code_; }

 private:
  SystemCalibrationErrorCode code_;
};

/// One rest pose: its name (for messages), the joint readings, the fingertip's distorted pixels
/// per camera (empty: that camera did not see it).
struct FingertipObservation {
  std::string pose;
  Eigen::Vector3d joints_rad = Eigen::Vector3d::Zero();
  std::optional<Eigen::Vector2d> pixel_px[2];
};

struct SystemCalibrationOptions {
  bool refine_links = false;       ///< also l2, l3, l4 (l1 is the gauge: see above)
  bool refine_extrinsics = false;  ///< also the right camera's pose relative to the left (6)
  /// Also each camera's focal length and image centre (6). Poorly conditioned (a centre shift is
  /// nearly a camera rotation): the normalised JᵀJ's relative eigenvalue falls to about 1e-6
  /// (domain/README.md §8.2), but with refine_links it is the best set at the `large` errors.
  bool refine_intrinsics = false;
  int min_poses = 8;               ///< refuse fewer (TooFewPoses), whatever the parameter count
  /// A parameter whose direction in the normalised JᵀJ has an eigenvalue below this fraction of
  /// the largest is unconstrained by the poses (Degenerate, naming the parameter it loads most).
  double min_relative_eigenvalue = 1e-10;
  int max_iterations = 200;
  /// A starting finger whose tips land over this (pixel RMS) from where they were seen, or not in
  /// the images at all, is first moved to the base pose that aligns its tips with the tips
  /// triangulated through the rig (Umeyama, rigid): a finger file made without the rig (the world
  /// of `rhecs calibrate stereo` is the left camera's) needs no hand-made guess of its base.
  double align_above_px = 50.0;
};

/// One estimated parameter: its name ("base_x_m", "base_rx_rad", "joint_offset_2_rad", "l3_m",
/// "right_tx_m", ... as listed above), the value and its 1σ from σ̂² (JᵀJ)⁻¹, σ̂² = |r|² / (4N − P).
struct ParameterEstimate {
  std::string name;
  double value = 0.0;
  double std = 0.0;
};

struct PoseResidual {
  std::string pose;
  Eigen::Vector2d error_px[2];  ///< projected − measured, per camera, at the solution
};

struct SystemCalibration {
  FingerKinematics finger;  ///< the corrected finger (base pose, offsets, links), limits unchanged
  StereoRig rig;            ///< the rig: its right camera moved (refine_extrinsics), its intrinsics (refine_intrinsics)
  std::vector<ParameterEstimate> parameters;
  std::vector<PoseResidual> residuals;  ///< one per pose, in the input's order
  double rms_px = 0.0;                  ///< sqrt(Σ |error|² / (2N)) over both cameras (per-pixel-pair RMS)
  double initial_rms_px = 0.0;          ///< the same with the starting rig and finger
  int iterations = 0;
  /// The smallest eigenvalue of JᵀJ normalised to a unit diagonal over the largest, at the
  /// solution: how well the poses condition the parameters (the Degenerate test's figure).
  double relative_eigenvalue = 0.0;
};

/// Starts from `rig` and `finger`; the finger's limits, l1_m and base_rotation_rad.z() are kept.
/// Refusals (SystemCalibrationError), in this order: InvalidInput; Unseen (the first pose a camera
/// did not see); TooFewPoses (< options.min_poses, or 4N ≤ P); NoConvergence where the starting
/// model does not project a pose; Degenerate at the start; NoConvergence; Degenerate at the
/// solution. Nothing else is thrown for bad data.
SystemCalibration calibrateSystem(const std::vector<FingertipObservation>& poses, const StereoRig& rig,
                                  const FingerKinematics& finger, const SystemCalibrationOptions& options = {});

/// A joint-pose set that spans the workspace within the limits (a grid over the three joints,
/// keeping `margin_rad` from each limit, with fingertips in front of both cameras of `rig`; no
/// floor: a tip below the base plane is kept):
/// `per_joint`³ poses before the visibility cut (inside both images), q1 outermost, q3 innermost.
/// For the calibration pipeline and tests. Throws std::invalid_argument for per_joint < 1 or a
/// margin of half a joint's range or more.
std::vector<Eigen::Vector3d> calibrationPoses(const FingerKinematics& finger, const StereoRig& rig, int per_joint = 3,
                                              double margin_rad = 0.15);

/// The pose log, `poses.csv` (what the calibration pipeline records, what `rhecs calibrate system`
/// reads): a header line kObservationCsvHeader, then a row per pose; an unseen camera's two cells
/// are empty. Numbers are the shortest decimals that read back bit-identical (std::to_chars).
inline constexpr const char* kObservationCsvHeader = "pose,q1_rad,q2_rad,q3_rad,u1_px,v1_px,u2_px,v2_px";
/// One row, no newline; throws std::invalid_argument for a pose name that is empty or holds a comma
/// or line break, or a non-finite number.
std::string observationCsvRow(const FingertipObservation& observation);
/// Strict: throws std::runtime_error naming display_name:line and what would be valid.
std::vector<FingertipObservation> observationsFromCsv(const std::string& text, const std::string& display_name);

}  // namespace rhecs
