#pragma once
// The linear (DLT) triangulation as OpenCV does it (cv::triangulatePoints on normalised
// coordinates, through projection matrices built from the rig's poses, eq. 4), computed here
// and tested equal to OpenCV's.
#include <opencv2/core/matx.hpp>

#include "rhecs/domain/stereo_rig.hpp"
#include "rhecs/domain/triangulation.hpp"

namespace rhecs::geometry {

/// OpenCV's projection matrix of a camera on normalised coordinates (x/z, y/z): since
/// x_c = Rᵀ x_w + T (eq. 4), P = [Rᵀ | T].
cv::Matx34d normalisedProjection(const CameraModel& camera);

class DltTriangulation {
 public:
  explicit DltTriangulation(const StereoRig& rig);
  /// The point from undistorted sensor coordinates (m) in both cameras; quality: its reprojection
  /// error in camera 1, px.
  Triangulated operator()(const Eigen::Vector2d& undistorted1_m, const Eigen::Vector2d& undistorted2_m) const;

 private:
  StereoRig rig_;
  cv::Matx34d P_[2];
};

}  // namespace rhecs::geometry
