#pragma once
// The camera model of the paper (paper §5, Tsai's model; domain/README.md §2), with the physical
// pan-tilt head of domain/README.md §2.5 instead of the paper's P(α, β) (paper §5.1).
//
// Conventions, kept here and nowhere else:
//  * world → camera, paper eq. 4 (row vectors): [xc yc zc] = [xw yw zw] R + T, i.e. with
//    column vectors x_c = Rᵀ x_w + T; R = Rx(θx)·Ry(θy)·Rz(θz) with the matrices as printed.
//  * camera frame: z along the optical axis (forward), x right in the image, y down.
//  * sensor plane: undistorted Xu = f xc/zc, Yu = f yc/zc (metres); Tsai radial distortion
//    Xu = Xd (1 + q ρ²), ρ² = Xd² + Yd² (eqs. 5–7); pixels u = sx Xd/dx + cx, v = Yd/dy + cy.
//  * or, instead of Tsai's q, OpenCV's lens model (k1 k2 p1 p2 k3) on normalised coordinates
//    x = Xu / f: Xd = f · D(Xu / f) (cv::projectPoints' distortion), the same pixel mapping.
//    A camera follows one model or the other, never a mix.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>

namespace rhecs {

/// Which lens distortion a camera follows.
enum class LensModel {
  Tsai,    ///< one radial term q on the sensor plane (paper eqs. 5–7)
  OpenCv,  ///< OpenCV's k1 k2 p1 p2 k3 on normalised coordinates (calibrateCamera's default model)
};

/// OpenCV's distortion coefficients, in OpenCV's order; for x = (x, y) normalised, r² = x² + y²:
/// x_d = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2 x²), y_d likewise with p1 ↔ p2.
struct OpenCvDistortion {
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;
};

/// The camera's intrinsic parameters: Tsai's (focal length, scale factor, pitch, centre) and its
/// lens, Tsai's q or OpenCV's coefficients. Defaults: 640×480, 8 mm lens on a 1/3" CCD
/// (domain/README.md §2.6).
struct TsaiIntrinsics {
  double focal_m = 0.008;           ///< f, effective focal length
  double scale_x = 1.0;             ///< sx, horizontal scale factor
  double pitch_x_m = 7.5e-6;        ///< dx, pixel pitch along x
  double pitch_y_m = 7.5e-6;        ///< dy
  double centre_x_px = 320.0;       ///< cx, image centre
  double centre_y_px = 240.0;       ///< cy
  double kappa_per_m2 = 0.0;        ///< q, radial distortion coefficient (1/m² of sensor); LensModel::Tsai
  LensModel lens = LensModel::Tsai;
  OpenCvDistortion opencv;          ///< LensModel::OpenCv
  int width_px = 640;
  int height_px = 480;

  double focalX_px() const { return scale_x * focal_m / pitch_x_m; }
  double focalY_px() const { return focal_m / pitch_y_m; }
};

/// Paper eq. 4's rotation: R = Rx(θx)·Ry(θy)·Rz(θz), matrices exactly as printed.
Eigen::Matrix3d paperRotation(double theta_x_rad, double theta_y_rad, double theta_z_rad);
/// Inverse of paperRotation for |θy| < 90°: (θx, θy, θz).
Eigen::Vector3d paperAngles(const Eigen::Matrix3d& R);

/// World → camera in the paper's convention: x_c = Rᵀ x_w + T.
struct CameraPose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d T = Eigen::Vector3d::Zero();

  /// From the camera's pose in the world (camera → world: rotation of the camera axes and the
  /// optical centre).
  static CameraPose fromCameraToWorld(const Eigen::Isometry3d& camera_to_world);
  /// A camera at `centre` looking at `target`, image "up" towards `up` (world).
  static CameraPose lookAt(const Eigen::Vector3d& centre, const Eigen::Vector3d& target,
                           const Eigen::Vector3d& up = Eigen::Vector3d::UnitZ());
  Eigen::Isometry3d cameraToWorld() const;
  Eigen::Vector3d centre() const { return -R * T; }  ///< optical centre in the world
};

/// Radial distortion on the sensor plane (metres).
Eigen::Vector2d undistortSensor(const Eigen::Vector2d& distorted_m, double kappa_per_m2);  ///< eqs. 5–6, closed form
/// The inverse: the distorted point whose undistortion is `undistorted_m` (Newton on the radial
/// cubic q r³ + r − ru = 0). nullopt where no distorted point maps there (q < 0, far out).
std::optional<Eigen::Vector2d> distortSensor(const Eigen::Vector2d& undistorted_m, double kappa_per_m2);

/// OpenCV's distortion of a normalised point (x = Xu / f), as cv::projectPoints applies it.
Eigen::Vector2d distortNormalised(const Eigen::Vector2d& x, const OpenCvDistortion& d);
/// ∂ distortNormalised / ∂x, analytic.
Eigen::Matrix2d distortNormalisedJacobian(const Eigen::Vector2d& x, const OpenCvDistortion& d);
/// Its inverse by Newton's method from x = x_d; nullopt where it does not converge (beyond where
/// the polynomial folds over: a calibration holds only over the image it was made from).
std::optional<Eigen::Vector2d> undistortNormalised(const Eigen::Vector2d& distorted, const OpenCvDistortion& d);

struct Ray {
  Eigen::Vector3d origin;     ///< the optical centre, world
  Eigen::Vector3d direction;  ///< unit, world
};

class CameraModel {
 public:
  CameraModel() = default;
  CameraModel(const TsaiIntrinsics& intrinsics, const CameraPose& pose) : k_(intrinsics), pose_(pose) {}

  const TsaiIntrinsics& intrinsics() const { return k_; }
  const CameraPose& pose() const { return pose_; }
  void setPose(const CameraPose& pose) { pose_ = pose; }

  Eigen::Vector3d toCamera(const Eigen::Vector3d& world) const { return pose_.R.transpose() * world + pose_.T; }
  Eigen::Vector2d sensorToPixel(const Eigen::Vector2d& distorted_m) const;
  Eigen::Vector2d pixelToSensor(const Eigen::Vector2d& pixel) const;
  /// Undistorted → distorted sensor point (metres) by the camera's lens model; nullopt where the
  /// model has no inverse there.
  std::optional<Eigen::Vector2d> distort(const Eigen::Vector2d& undistorted_m) const;
  /// Distorted → undistorted sensor point (metres). Tsai: closed form (eqs. 5–6). OpenCV: Newton;
  /// nullopt where it fails, which loading a calibration file rules out inside the image.
  std::optional<Eigen::Vector2d> undistort(const Eigen::Vector2d& distorted_m) const;
  /// A distorted pixel's undistorted sensor point (what geometry.undistort emits).
  std::optional<Eigen::Vector2d> undistortPixel(const Eigen::Vector2d& pixel) const { return undistort(pixelToSensor(pixel)); }

  /// World point → distorted pixel. nullopt behind the camera (zc ≤ 0) or where distortion has no inverse.
  std::optional<Eigen::Vector2d> projectPoint(const Eigen::Vector3d& world) const;
  /// World point → undistorted sensor coordinates (Xu, Yu), metres. nullopt behind the camera.
  std::optional<Eigen::Vector2d> projectUndistorted(const Eigen::Vector3d& world) const;
  /// Distorted pixel → the world ray through it (undistortion, then through (Xu, Yu, f)).
  Ray backProject(const Eigen::Vector2d& pixel) const;
  /// Undistorted sensor point → the world ray through it.
  Ray rayThroughSensor(const Eigen::Vector2d& undistorted_m) const;
  /// ∂(u, v)/∂(x_w, y_w, z_w) of projectPoint, analytic. Requires the point in front of the camera.
  Eigen::Matrix<double, 2, 3> imageJacobian(const Eigen::Vector3d& world) const;
  bool inImage(const Eigen::Vector2d& pixel) const {
    return pixel.x() >= 0 && pixel.y() >= 0 && pixel.x() <= k_.width_px && pixel.y() <= k_.height_px;
  }

 private:
  TsaiIntrinsics k_;
  CameraPose pose_;
};

/// A pan-tilt head (domain/README.md §2.5; not the paper's P(α, β) of paper §5.1): pan α about
/// the head's vertical axis, then tilt β about its horizontal axis after the pan, both through the
/// head's centre; the camera sits in the tilted frame at `camera_in_head`. Head frame: x forward
/// (the camera's optical axis at α = β = 0), y left, z up. Positive tilt looks down.
struct PanTiltHead {
  Eigen::Isometry3d head_to_world = Eigen::Isometry3d::Identity();
  Eigen::Vector3d camera_offset_m = Eigen::Vector3d::Zero();  ///< optical centre in the tilted frame

  /// The tilted frame (head_to_world · pan(α) · tilt(β)) → world.
  Eigen::Isometry3d tiltedToWorld(double pan_rad, double tilt_rad) const;
  /// The camera's pose for the given angles.
  CameraPose cameraPose(double pan_rad, double tilt_rad) const;
  /// A head at `centre` whose camera, at α = β = 0, looks at `target` (camera at the head centre).
  static PanTiltHead facing(const Eigen::Vector3d& centre, const Eigen::Vector3d& target);
};

/// The fixed rotation from the head's tilted frame (x forward, y left, z up) to the camera
/// frame's axes (z forward, x right, y down).
Eigen::Matrix3d cameraAxesInHead();

}  // namespace rhecs
