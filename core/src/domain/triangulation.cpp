#include "rhecs/domain/triangulation.hpp"

#include <cmath>

namespace rhecs {

Triangulated triangulateMidpoint(const Ray& r1, const Ray& r2) {
  // ∂f/∂t = ∂f/∂t' = 0 (the paper's st2): a 2×2 linear system in t, t'.
  const Eigen::Vector3d w = r1.origin - r2.origin;
  const double a = r1.direction.dot(r1.direction), b = r1.direction.dot(r2.direction), c = r2.direction.dot(r2.direction);
  const double d = r1.direction.dot(w), e = r2.direction.dot(w);
  const double det = a * c - b * b;
  if (!(std::abs(det) > 1e-14 * a * c)) return {std::nullopt, 0, "the rays are parallel"};
  const double t1 = (b * e - c * d) / det, t2 = (a * e - b * d) / det;
  const Eigen::Vector3d p1 = r1.origin + t1 * r1.direction, p2 = r2.origin + t2 * r2.direction;
  if (t1 <= 0 || t2 <= 0) return {std::nullopt, (p1 - p2).norm(), "the rays meet behind a camera"};
  return {(p1 + p2) / 2, (p1 - p2).norm(), ""};
}

Eigen::Matrix3d essentialMatrix(const StereoRig& rig) {
  // Camera frames: x_ci = R_iᵀ x_w + T_i. From camera 1 to camera 2: x_c2 = R21 x_c1 + t21.
  const CameraPose &p1 = rig.camera[0].pose(), &p2 = rig.camera[1].pose();
  const Eigen::Matrix3d R21 = p2.R.transpose() * p1.R;
  const Eigen::Vector3d t21 = p2.T - R21 * p1.T;
  Eigen::Matrix3d tx;
  tx << 0, -t21.z(), t21.y(), t21.z(), 0, -t21.x(), -t21.y(), t21.x(), 0;
  return (tx * R21).transpose();  // x2ᵀ [t]× R x1 = 0  ⇔  x1ᵀ ([t]× R)ᵀ x2 = 0
}

Triangulated triangulateOptimal(const StereoRig& rig, const Eigen::Vector2d& u1, const Eigen::Vector2d& u2) {
  const double f1 = rig.camera[0].intrinsics().focal_m, f2 = rig.camera[1].intrinsics().focal_m;
  const Eigen::Vector3d x1(u1.x() / f1, u1.y() / f1, 1), x2(u2.x() / f2, u2.y() / f2, 1);
  const Eigen::Matrix3d E = essentialMatrix(rig);
  // niter2 (Lindstrom 2010, listing 3), with S = [I2 0].
  const Eigen::Matrix2d Et = E.topLeftCorner<2, 2>();
  Eigen::Vector2d n1 = (E * x2).head<2>(), n2 = (E.transpose() * x1).head<2>();
  const double a = n1.dot(Et * n2), b = 0.5 * (n1.squaredNorm() + n2.squaredNorm()), c = x1.dot(E * x2);
  const double disc = b * b - a * c;
  if (disc < 0 || b <= 0) return {std::nullopt, 0, "degenerate epipolar geometry"};
  const double lambda = c / (b + std::sqrt(disc));
  Eigen::Vector2d dx1 = lambda * n1, dx2 = lambda * n2;
  n1 -= Et * dx2;
  n2 -= Et.transpose() * dx1;
  dx1 = (dx1.dot(n1) / n1.squaredNorm()) * n1;
  dx2 = (dx2.dot(n2) / n2.squaredNorm()) * n2;
  const Eigen::Vector2d c1 = f1 * (x1.head<2>() - dx1), c2 = f2 * (x2.head<2>() - dx2);
  Triangulated t = triangulateMidpoint(rig.camera[0].rayThroughSensor(c1), rig.camera[1].rayThroughSensor(c2));
  // Quality: the size of the correction, in camera-1 pixels.
  t.quality = std::hypot(dx1.norm() * f1 / rig.camera[0].intrinsics().pitch_y_m, dx2.norm() * f2 / rig.camera[1].intrinsics().pitch_y_m);
  return t;
}

}  // namespace rhecs
