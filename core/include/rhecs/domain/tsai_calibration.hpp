#pragma once
// Tsai's two-stage camera calibration (R. Y. Tsai, "A versatile camera calibration technique for
// high-accuracy 3D machine vision metrology using off-the-shelf TV cameras and lenses", IEEE J.
// Robotics and Automation RA-3(4), 1987), coplanar target, as pure functions (domain/README.md §8.1).
//
// The model is the repository's, camera_model.hpp (domain/README.md §2): x_c = Rᵀ x_w + T (paper
// eq. 4), Xu = f xc/zc, Xu = Xd (1 + q ρ²) (eqs. 5–7), u = sx Xd/dx + cx, v = Yd/dy + cy. In Tsai's
// notation, x_c = M x_w + T with M = [r1 r2 r3; r4 r5 r6; r7 r8 r9]: here M = Rᵀ.
//
// The steps (calibrateTsai):
//  1. per view, stage 1: the radial alignment constraint Xd yc = Yd xc, linear in
//     (r1, r2, Tx, r4, r5)/Ty for zw = 0; |Ty|, its sign from a far point, R completed and
//     orthonormalised, Tx;
//  2. per view, stage 2: f and Tz by linear least squares ignoring distortion, then
//     Levenberg–Marquardt on (f, Tz, q) with the pixel reprojection error;
//  3. one outer Levenberg–Marquardt over the shared intrinsics (f, q, and cx, cy unless fixed)
//     and every view's pose (6 each), minimising the pixel reprojection error of
//     CameraModel::projectPoint.
#include <stdexcept>
#include <string>
#include <vector>

#include "rhecs/domain/camera_model.hpp"

namespace rhecs {

/// Why a calibration was refused (in the manner of ViSP's vpTrackingException codes).
enum class TsaiErrorCode {
  InvalidInput,   ///< sizes differ, a target point off the plane zw = 0, a non-positive pitch, no view
  TooFewPoints,   ///< fewer than 5 points in a view (stage 1 has 5 unknowns)
  Degenerate,     ///< the data do not determine the parameters (collinear points; target plane
                  ///< parallel to the image plane in every view, where stage 2 cannot separate f and Tz)
  NoConvergence,  ///< the outer Levenberg–Marquardt ran out of iterations or of valid projections
};
const char* toString(TsaiErrorCode code);

class TsaiCalibrationError : public std::runtime_error {
 public:
  TsaiCalibrationError(TsaiErrorCode code, const std::string& message);
  TsaiErrorCode code() const noexcept { return code_; }

 private:
  TsaiErrorCode code_;
};

/// One view of a coplanar target: its points (zw = 0, any unit: metres, or squares) and their
/// distorted pixels, in the same order.
struct TsaiView {
  std::vector<Eigen::Vector3d> target_m;
  std::vector<Eigen::Vector2d> pixels_px;
};

struct TsaiCalibrationOptions {
  /// What is known beforehand: pitch_x_m, pitch_y_m, scale_x (1 for a coplanar target: Tsai's
  /// coplanar method cannot estimate sx), width_px, height_px, and the centre guess centre_x_px,
  /// centre_y_px (normally the image centre), lens Tsai's. focal_m and kappa_per_m2 are ignored.
  TsaiIntrinsics known;
  bool refine_centre = true;   ///< free cx, cy in the outer LM (domain/README.md §8.1)
  int max_iterations = 200;    ///< of the outer LM
  /// Below this angle between the target's normal and the optical axis, stage 2 of a view is
  /// treated as singular: zc is (nearly) the same for every point, so only f/Tz is observable
  /// (Tsai recommends ≥ 30°). Such a view takes f from the other views; if every view is below
  /// it, the calibration is refused (Degenerate).
  double min_tilt_rad = 0.0873;  // 5°
};

/// Stages 1 and 2 of one view (exposed for tests and diagnostics).
struct TsaiViewEstimate {
  CameraPose pose;
  double focal_m = 0.0;
  double kappa_per_m2 = 0.0;
  double tilt_rad = 0.0;         ///< angle between the target's normal and the optical axis
  bool focal_separable = false;  ///< false: stage 2 singular (see min_tilt_rad); f, Tz, q not estimated
  int iterations = 0;            ///< of the stage-2 LM
};

struct TsaiCalibration {
  TsaiIntrinsics intrinsics;
  std::vector<CameraPose> poses;     ///< one per view, x_c = Rᵀ x_w + T
  std::vector<double> view_rms_px;   ///< sqrt(Σ |pixel error|² / n) per view (OpenCV's definition)
  double rms_px = 0.0;               ///< the same over all points of all views
  int iterations = 0;                ///< of the outer LM
  /// 1σ of the intrinsics from the outer LM's covariance σ̂² (JᵀJ)⁻¹, σ̂² = |r|² / (2n − P):
  /// valid for independent pixel noise of equal variance; 0 for a fixed centre.
  double focal_std_m = 0.0;
  double kappa_std_per_m2 = 0.0;
  double centre_x_std_px = 0.0;
  double centre_y_std_px = 0.0;
};

/// Stages 1 and 2 on one view, the centre fixed at options.known's. Throws TsaiCalibrationError
/// (InvalidInput, TooFewPoints, Degenerate for collinear points); a view whose stage 2 is
/// singular is returned with focal_separable = false.
TsaiViewEstimate tsaiSingleView(const TsaiView& view, const TsaiCalibrationOptions& options);

/// The whole calibration: stages 1 and 2 per view, then the outer LM. Throws TsaiCalibrationError.
TsaiCalibration calibrateTsai(const std::vector<TsaiView>& views, const TsaiCalibrationOptions& options);

/// sqrt(Σ |projectPoint(x_w) − pixel|² / n); +inf if a point does not project.
double reprojectionRms(const CameraModel& camera, const TsaiView& view);

}  // namespace rhecs
