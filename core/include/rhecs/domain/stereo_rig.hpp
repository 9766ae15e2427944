#pragma once
// Two cameras observing one point: the paper's g(r) = (u1, u2, u3, u4) and its Jacobian.
#include <Eigen/Core>
#include <optional>
#include <string>

#include "rhecs/domain/camera_model.hpp"

namespace rhecs {

struct StereoRig {
  CameraModel camera[2];  ///< camera 1 (left) and camera 2 (right)

  /// g(r): the distorted pixels of a world point in both cameras, (u1, v1, u2, v2).
  std::optional<Eigen::Vector4d> observe(const Eigen::Vector3d& world) const;
  /// J_g(r) = ∂g/∂r, 4×3, analytic.
  Eigen::Matrix<double, 4, 3> jacobian(const Eigen::Vector3d& world) const;
};

/// Calibration file I/O. The format (units in the keys):
///   cameras:
///     - name: left
///       focal_m: 0.008           # f
///       scale_x: 1.0             # sx
///       pitch_m: [7.5e-6, 7.5e-6]  # dx, dy
///       centre_px: [320, 240]    # cx, cy
///       lens: tsai               # or opencv (default tsai)
///       kappa_per_m2: 1200       # q, Tsai radial coefficient (lens: tsai)
///       distortion: [k1, k2, p1, p2, k3]  # OpenCV's coefficients (lens: opencv), on x = Xu / f
///       size_px: [640, 480]
///       rotation_xyz_rad: [θx, θy, θz]   # paper eq. 4: R = Rx·Ry·Rz
///       translation_m: [Tx, Ty, Tz]      # x_c = Rᵀ x_w + T
///     - name: right
///       ...
/// Throws std::runtime_error naming the file, line and key on any problem (an OpenCV lens that
/// does not invert within its image, too). saveStereoRig writes whole or not at all.
StereoRig loadStereoRig(const std::string& path);
void saveStereoRig(const StereoRig& rig, const std::string& path);
std::string stereoRigToYaml(const StereoRig& rig);
StereoRig stereoRigFromYaml(const std::string& text, const std::string& display_name);

}  // namespace rhecs

namespace rhecs {
/// The paper's rig (paper §9; domain/README.md §2.6): two heads 0.90 m from the workspace centre
/// along x, 0.30 m apart along y, looking back along −x; 640×480, f = 8 mm, 7.5 µm pixels
/// (f ≈ 1067 px), mild barrel distortion. Camera 1 (left in the images) is at y < 0.
struct DefaultRig {
  static Eigen::Vector3d workspaceCentre() { return {0.10, 0.0, 0.03}; }
  static TsaiIntrinsics intrinsics();
  static PanTiltHead head(int camera);  ///< 0 or 1
  static StereoRig rig();               ///< both cameras at pan = tilt = 0
};
}  // namespace rhecs
