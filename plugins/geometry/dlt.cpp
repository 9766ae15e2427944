#include "dlt.hpp"

#include <Eigen/Cholesky>
#include <cmath>

namespace rhecs::geometry {

cv::Matx34d normalisedProjection(const CameraModel& camera) {
  cv::Matx34d P;
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) P(r, k) = camera.pose().R(k, r);
    P(r, 3) = camera.pose().T[r];
  }
  return P;
}

DltTriangulation::DltTriangulation(const StereoRig& rig)
    : rig_(rig), P_{normalisedProjection(rig.camera[0]), normalisedProjection(rig.camera[1])} {}

Triangulated DltTriangulation::operator()(const Eigen::Vector2d& s1, const Eigen::Vector2d& s2) const {
  // What cv::triangulatePoints does for each point: the rows x P₃ − P₁ and y P₃ − P₂ of both
  // cameras, and the homogeneous point as the right singular vector of their least singular
  // value. Done here by inverse iteration (below): OpenCV's call costs 5.7 µs a point in array
  // handling.
  Eigen::Matrix4d A;
  for (int c = 0; c < 2; ++c) {
    const Eigen::Vector2d x = (c == 0 ? s1 : s2) / rig_.camera[c].intrinsics().focal_m;
    for (int k = 0; k < 4; ++k) {
      A(2 * c, k) = x.x() * P_[c](2, k) - P_[c](0, k);
      A(2 * c + 1, k) = x.y() * P_[c](2, k) - P_[c](1, k);
    }
  }
  // The right singular vector of A's least singular value is the eigenvector of AᵀA's least
  // eigenvalue λ₄, found by inverse iteration: each solve shrinks the other directions by
  // λ₄ / λ₃ or less (λ₃ ~ sin² of the rays' angle, 0.1 for this rig; λ₄ ≈ 0, a residual squared):
  // iterated until the step is at rounding, at most 8 times.
  // The shift of 1e-14 of the trace keeps the matrix invertible when λ₄ = 0 (exact data).
  const Eigen::Matrix4d AtA = A.transpose() * A;
  const Eigen::LDLT<Eigen::Matrix4d> solve(AtA + 1e-14 * AtA.trace() * Eigen::Matrix4d::Identity());
  Eigen::Vector4d X(0, 0, 0, 1);  // not orthogonal to the answer: the point is at a finite distance
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector4d next = solve.solve(X).normalized();
    const double step = std::min((next - X).norm(), (next + X).norm());  // the sign is free
    X = next;
    if (step < 1e-15) break;
  }
  if (!(std::abs(X[3]) > 1e-12 * X.head<3>().norm())) return {std::nullopt, 0, "point at infinity"};
  const Eigen::Vector3d x = X.head<3>() / X[3];
  const auto reprojected = rig_.camera[0].projectUndistorted(x);
  if (!reprojected) return {std::nullopt, 0, "behind camera 1"};
  return {x, (*reprojected - s1).norm() / rig_.camera[0].intrinsics().pitch_y_m, ""};
}

}  // namespace rhecs::geometry
