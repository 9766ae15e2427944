#include "rhecs/domain/finger_kinematics.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

namespace rhecs {

bool JointLimits::contains(const Eigen::Vector3d& q, double tol) const {
  return ((q.array() >= min_rad.array() - tol) && (q.array() <= max_rad.array() + tol)).all();
}
Eigen::Vector3d JointLimits::clamp(const Eigen::Vector3d& q) const { return q.cwiseMax(min_rad).cwiseMin(max_rad); }
Eigen::Vector3d JointLimits::clampSpeed(const Eigen::Vector3d& v) const {
  return v.cwiseMax(-max_speed_rad_s).cwiseMin(max_speed_rad_s);
}

Eigen::Matrix3d FingerGeometry::baseRotation() const {
  const double angle = base_rotation_rad.norm();
  return angle > 0 ? Eigen::AngleAxisd(angle, base_rotation_rad / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
}

namespace {
/// R_base · v, and v itself (not a product with the identity) for an unrotated base, so that
/// such a finger's figures are exactly those of the paper's formulas (domain/README.md §1.2).
Eigen::Vector3d toWorld(const FingerGeometry& g, const Eigen::Vector3d& v) {
  return g.base_rotation_rad.isZero(0.0) ? v : Eigen::Vector3d(g.baseRotation() * v);
}
}  // namespace

Eigen::Vector3d FingerKinematics::forward(const Eigen::Vector3d& q) const {
  const Eigen::Vector3d t = q + g_.joint_offset_rad;
  const double R = g_.l2_m + g_.l3_m * std::cos(t[1]) + g_.l4_m * std::cos(t[2]);
  return g_.base_m + toWorld(g_, Eigen::Vector3d(R * std::cos(t[0]), R * std::sin(t[0]),
                                                 g_.l1_m + g_.l3_m * std::sin(t[1]) + g_.l4_m * std::sin(t[2])));
}

Eigen::Matrix3d FingerKinematics::jacobian(const Eigen::Vector3d& q) const {
  const Eigen::Vector3d t = q + g_.joint_offset_rad;
  const double c1 = std::cos(t[0]), s1 = std::sin(t[0]), c2 = std::cos(t[1]), s2 = std::sin(t[1]),
               c3 = std::cos(t[2]), s3 = std::sin(t[2]);
  const double R = g_.l2_m + g_.l3_m * c2 + g_.l4_m * c3;
  Eigen::Matrix3d J;
  J << -R * s1, -g_.l3_m * s2 * c1, -g_.l4_m * s3 * c1,
        R * c1, -g_.l3_m * s2 * s1, -g_.l4_m * s3 * s1,
        0,       g_.l3_m * c2,       g_.l4_m * c3;
  if (g_.base_rotation_rad.isZero(0.0)) return J;
  return g_.baseRotation() * J;
}

namespace {
double wrapPi(double a) { return std::remainder(a, 2 * std::numbers::pi); }
std::string mm(double m) {
  std::ostringstream o;
  o.precision(4);
  o << m * 1e3 << " mm";
  return o.str();
}
}  // namespace

IkSolution FingerKinematics::inverse(const Eigen::Vector3d& tip, Elbow elbow) const {
  const Eigen::Vector3d p = g_.base_rotation_rad.isZero(0.0) ? Eigen::Vector3d(tip - g_.base_m)
                                                             : Eigen::Vector3d(g_.baseRotation().transpose() * (tip - g_.base_m));
  if (!p.allFinite()) return {std::nullopt, "target is not a finite point"};
  const double r_xy = std::hypot(p.x(), p.y());
  if (r_xy < 1e-9) return {std::nullopt, "target on the θ1 axis (x = y = 0): θ1 is undefined"};
  const double l3 = g_.l3_m, l4 = g_.l4_m;
  const double theta1 = std::atan2(p.y(), p.x());                  // eq. 1
  const double a = r_xy - g_.l2_m, b = p.z() - g_.l1_m;
  const double rho = std::hypot(a, b);
  if (rho < 1e-12) return {std::nullopt, "target at the θ2 joint: θ2 is undefined"};
  const double k = a * a + b * b + l3 * l3 - l4 * l4;
  // cos(θ2 − atan2(b, a)) = k / (2 l3 ρ): the corrected eq. 2 (domain/README.md §1.3, §1.4).
  double c = k / (2 * l3 * rho);
  if (std::abs(c) > 1) {
    if (std::abs(c) > 1 + 1e-12)
      return {std::nullopt, "target " + mm(rho) + " from the θ2 joint, outside the reach [" + mm(std::abs(l3 - l4)) +
                                ", " + mm(l3 + l4) + "]"};
    c = std::copysign(1.0, c);  // on the boundary (stretched or folded) within rounding
  }
  const double phi = std::atan2(b, a), spread = std::acos(c);
  const double theta2 = elbow == Elbow::Up ? phi + spread : phi - spread;
  // atan2, not the paper's asin: θ3 may exceed ±90°; eq. 3 corrected (domain/README.md §1.3).
  const double theta3 = std::atan2(b - l3 * std::sin(theta2), a - l3 * std::cos(theta2));
  Eigen::Vector3d q(theta1, theta2, theta3);
  q -= g_.joint_offset_rad;
  for (int i = 0; i < 3; ++i) q[i] = wrapPi(q[i]);
  return {q, ""};
}

IkSolution FingerKinematics::inverseNearest(const Eigen::Vector3d& tip, const Eigen::Vector3d& current,
                                            std::optional<Elbow> elbow) const {
  std::optional<Eigen::Vector3d> best;
  std::string reason;
  for (Elbow e : {Elbow::Up, Elbow::Down}) {
    if (elbow && *elbow != e) continue;
    IkSolution s = inverse(tip, e);
    if (!s.ok()) return s;  // unreachable for one elbow is unreachable for both
    if (!limits_.contains(*s.joints_rad)) {
      std::ostringstream o;
      o << (e == Elbow::Up ? "elbow-up" : "elbow-down") << " solution (" << s.joints_rad->transpose()
        << ") rad is outside the joint limits";
      reason += (reason.empty() ? "" : "; ") + o.str();
      continue;
    }
    if (!best || (*s.joints_rad - current).norm() < (*best - current).norm()) best = s.joints_rad;
  }
  if (!best) return {std::nullopt, reason};
  return {best, ""};
}

}  // namespace rhecs
