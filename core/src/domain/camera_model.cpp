#include "rhecs/domain/camera_model.hpp"

#include <cmath>

namespace rhecs {

Eigen::Matrix3d paperRotation(double tx, double ty, double tz) {
  const double cx = std::cos(tx), sx = std::sin(tx), cy = std::cos(ty), sy = std::sin(ty), cz = std::cos(tz),
               sz = std::sin(tz);
  Eigen::Matrix3d Rx, Ry, Rz;
  Rx << 1, 0, 0, 0, cx, sx, 0, -sx, cx;
  Ry << cy, 0, -sy, 0, 1, 0, sy, 0, cy;
  Rz << cz, sz, 0, -sz, cz, 0, 0, 0, 1;
  return Rx * Ry * Rz;
}

Eigen::Vector3d paperAngles(const Eigen::Matrix3d& R) {
  // Rx·Ry·Rz has first row (cy cz, cy sz, −sy), and R(1,2) = sx cy, R(2,2) = cx cy.
  return {std::atan2(R(1, 2), R(2, 2)), std::atan2(-R(0, 2), std::hypot(R(0, 0), R(0, 1))), std::atan2(R(0, 1), R(0, 0))};
}

CameraPose CameraPose::fromCameraToWorld(const Eigen::Isometry3d& camera_to_world) {
  // x_c = R_wcᵀ (x_w − C): in the paper's form R = R_wc, T = −R_wcᵀ C.
  CameraPose p;
  p.R = camera_to_world.linear();
  p.T = -p.R.transpose() * camera_to_world.translation();
  return p;
}

CameraPose CameraPose::lookAt(const Eigen::Vector3d& centre, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - centre).normalized();
  const Eigen::Vector3d x = z.cross(up).normalized();  // image right
  const Eigen::Vector3d y = z.cross(x);                // image down
  Eigen::Isometry3d c2w = Eigen::Isometry3d::Identity();
  c2w.linear() << x, y, z;
  c2w.translation() = centre;
  return fromCameraToWorld(c2w);
}

Eigen::Isometry3d CameraPose::cameraToWorld() const {
  Eigen::Isometry3d c2w = Eigen::Isometry3d::Identity();
  c2w.linear() = R;
  c2w.translation() = centre();
  return c2w;
}

Eigen::Vector2d undistortSensor(const Eigen::Vector2d& d, double q) { return d * (1.0 + q * d.squaredNorm()); }

std::optional<Eigen::Vector2d> distortSensor(const Eigen::Vector2d& u, double q) {
  const double ru = u.norm();
  if (q == 0.0 || ru == 0.0) return u;
  // Radial cubic f(r) = q r³ + r − ru = 0. For q > 0, f is convex and increasing on r > 0 and
  // Newton from r = ru (where f > 0) descends monotonically to the root. For q < 0, f is concave
  // with its maximum at r* = 1/sqrt(−3q); a root exists only if f(r*) ≥ 0, and Newton from
  // r = ru (where f ≤ 0) climbs monotonically to it.
  if (q < 0) {
    const double r_star = 1.0 / std::sqrt(-3.0 * q);
    if (q * r_star * r_star * r_star + r_star - ru < 0) return std::nullopt;
  }
  double r = ru;
  for (int i = 0; i < 60; ++i) {
    const double f = q * r * r * r + r - ru, df = 3 * q * r * r + 1;
    const double step = f / df;
    r -= step;
    if (std::abs(step) <= 1e-17 + 1e-15 * r) break;
  }
  return u * (r / ru);
}

Eigen::Vector2d distortNormalised(const Eigen::Vector2d& x, const OpenCvDistortion& d) {
  const double r2 = x.squaredNorm(), radial = 1 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3)), xy = x.x() * x.y();
  return {x.x() * radial + 2 * d.p1 * xy + d.p2 * (r2 + 2 * x.x() * x.x()),
          x.y() * radial + d.p1 * (r2 + 2 * x.y() * x.y()) + 2 * d.p2 * xy};
}

Eigen::Matrix2d distortNormalisedJacobian(const Eigen::Vector2d& x, const OpenCvDistortion& d) {
  const double r2 = x.squaredNorm(), radial = 1 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
  const double dradial_dr2 = d.k1 + r2 * (2 * d.k2 + 3 * r2 * d.k3);  // ∂radial/∂(r²); ∂(r²)/∂x = 2x
  Eigen::Matrix2d J = radial * Eigen::Matrix2d::Identity() + 2 * dradial_dr2 * x * x.transpose();
  J(0, 0) += 2 * d.p1 * x.y() + 6 * d.p2 * x.x(), J(0, 1) += 2 * d.p1 * x.x() + 2 * d.p2 * x.y();
  J(1, 0) += 2 * d.p1 * x.x() + 2 * d.p2 * x.y(), J(1, 1) += 6 * d.p1 * x.y() + 2 * d.p2 * x.x();
  return J;
}

std::optional<Eigen::Vector2d> undistortNormalised(const Eigen::Vector2d& distorted, const OpenCvDistortion& d) {
  // Newton on D(x) = x_d: quadratic from the first step for any lens that does not fold over
  // within the image (cv::undistortPoints' fixed-point iteration is linear, and stops after a
  // count; this converges to rounding).
  Eigen::Vector2d x = distorted;
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector2d residual = distortNormalised(x, d) - distorted;
    if (residual.norm() <= 1e-15 * (1 + distorted.norm())) return x;
    const Eigen::Matrix2d J = distortNormalisedJacobian(x, d);
    if (std::abs(J.determinant()) < 1e-12) return std::nullopt;
    x -= J.inverse() * residual;
    if (!x.allFinite()) return std::nullopt;
  }
  return std::nullopt;
}

std::optional<Eigen::Vector2d> CameraModel::distort(const Eigen::Vector2d& u) const {
  if (k_.lens == LensModel::Tsai) return distortSensor(u, k_.kappa_per_m2);
  return k_.focal_m * distortNormalised(u / k_.focal_m, k_.opencv);
}

std::optional<Eigen::Vector2d> CameraModel::undistort(const Eigen::Vector2d& d) const {
  if (k_.lens == LensModel::Tsai) return undistortSensor(d, k_.kappa_per_m2);
  const auto x = undistortNormalised(d / k_.focal_m, k_.opencv);
  if (!x) return std::nullopt;
  return k_.focal_m * *x;
}

Eigen::Vector2d CameraModel::sensorToPixel(const Eigen::Vector2d& d) const {
  return {k_.scale_x * d.x() / k_.pitch_x_m + k_.centre_x_px, d.y() / k_.pitch_y_m + k_.centre_y_px};
}

Eigen::Vector2d CameraModel::pixelToSensor(const Eigen::Vector2d& p) const {
  return {(p.x() - k_.centre_x_px) * k_.pitch_x_m / k_.scale_x, (p.y() - k_.centre_y_px) * k_.pitch_y_m};
}

std::optional<Eigen::Vector2d> CameraModel::projectUndistorted(const Eigen::Vector3d& world) const {
  const Eigen::Vector3d c = toCamera(world);
  if (c.z() <= 0) return std::nullopt;
  return Eigen::Vector2d(k_.focal_m * c.x() / c.z(), k_.focal_m * c.y() / c.z());
}

std::optional<Eigen::Vector2d> CameraModel::projectPoint(const Eigen::Vector3d& world) const {
  auto u = projectUndistorted(world);
  if (!u) return std::nullopt;
  auto d = distort(*u);
  if (!d) return std::nullopt;
  return sensorToPixel(*d);
}

Ray CameraModel::rayThroughSensor(const Eigen::Vector2d& u) const {
  const Eigen::Vector3d d_camera(u.x(), u.y(), k_.focal_m);
  return {pose_.centre(), (pose_.R * d_camera).normalized()};
}

Ray CameraModel::backProject(const Eigen::Vector2d& pixel) const {
  // Inside the image the lens model inverts (loadStereoRig checks an OpenCV model over its
  // image); beyond, where Newton may fail, the ray through the distorted point.
  const Eigen::Vector2d d = pixelToSensor(pixel);
  return rayThroughSensor(undistort(d).value_or(d));
}

Eigen::Matrix<double, 2, 3> CameraModel::imageJacobian(const Eigen::Vector3d& world) const {
  const Eigen::Vector3d c = toCamera(world);
  const double f = k_.focal_m, iz = 1.0 / c.z();
  Eigen::Matrix<double, 2, 3> d_project;  // ∂(Xu, Yu)/∂x_c
  d_project << f * iz, 0, -f * c.x() * iz * iz, 0, f * iz, -f * c.y() * iz * iz;
  const Eigen::Vector2d xu(f * c.x() * iz, f * c.y() * iz);
  Eigen::Matrix2d d_distort;  // ∂Xd/∂Xu
  if (k_.lens == LensModel::OpenCv) {
    d_distort = distortNormalisedJacobian(xu / f, k_.opencv);  // Xd = f D(Xu / f)
  } else {
    const Eigen::Vector2d xd = distortSensor(xu, k_.kappa_per_m2).value_or(xu);
    // ∂Xu/∂Xd of eqs. 5–6, inverted: the distortion is the inverse map.
    const double q = k_.kappa_per_m2;
    d_distort = ((1 + q * xd.squaredNorm()) * Eigen::Matrix2d::Identity() + 2 * q * xd * xd.transpose()).inverse();
  }
  const Eigen::DiagonalMatrix<double, 2> d_pixel(k_.scale_x / k_.pitch_x_m, 1.0 / k_.pitch_y_m);
  return d_pixel * d_distort * d_project * pose_.R.transpose();
}

Eigen::Matrix3d cameraAxesInHead() {
  Eigen::Matrix3d m;  // columns: the camera's x (right), y (down), z (forward) in the head frame
  m << 0, 0, 1,
      -1, 0, 0,
      0, -1, 0;
  return m;
}

Eigen::Isometry3d PanTiltHead::tiltedToWorld(double pan_rad, double tilt_rad) const {
  // Pan about the head's z (up), then tilt about the panned frame's y (left): positive tilt
  // turns x (forward) towards −z, i.e. looks down.
  return head_to_world * Eigen::AngleAxisd(pan_rad, Eigen::Vector3d::UnitZ()) *
         Eigen::AngleAxisd(tilt_rad, Eigen::Vector3d::UnitY());
}

CameraPose PanTiltHead::cameraPose(double pan_rad, double tilt_rad) const {
  Eigen::Isometry3d camera_in_tilted = Eigen::Isometry3d::Identity();
  camera_in_tilted.linear() = cameraAxesInHead();
  camera_in_tilted.translation() = camera_offset_m;
  return CameraPose::fromCameraToWorld(tiltedToWorld(pan_rad, tilt_rad) * camera_in_tilted);
}

PanTiltHead PanTiltHead::facing(const Eigen::Vector3d& centre, const Eigen::Vector3d& target) {
  const Eigen::Vector3d x = (target - centre).normalized();
  const Eigen::Vector3d z = (Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitZ().dot(x) * x).normalized();
  const Eigen::Vector3d y = z.cross(x);
  PanTiltHead h;
  h.head_to_world.linear() << x, y, z;
  h.head_to_world.translation() = centre;
  return h;
}

}  // namespace rhecs
