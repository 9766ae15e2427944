#pragma once
// The finger as a 3-DOF arm (paper §4; its IK, paper eqs. 1–3, corrected: domain/README.md §1).
//
// θ1 rotates about the vertical axis through the base; θ2 lifts the first link (length l3) from
// the horizontal; θ3 is the absolute angle of the last link (length l4) from the horizontal.
// l1 is the height of the θ2 joint above the base plane, l2 its radial offset from the θ1 axis.
//   R = l2 + l3 cos θ2 + l4 cos θ3,   x = R cos θ1,   y = R sin θ1,   z = l1 + l3 sin θ2 + l4 sin θ3
// Joint *readings* q are what encoders and commands use; the angles are θ = q + joint_offset
// (a calibration parameter: zero for a perfect encoder). The base frame sits at base_m, rotated
// by base_rotation_rad in the world: tip = base_m + R_base · (x, y, z) (domain/README.md §1.2).
#include <Eigen/Core>
#include <optional>
#include <string>

namespace rhecs {

/// Link lengths: the paper's Table 2 (GRH, cm → m) as defaults (domain/README.md §1.7).
struct FingerGeometry {
  double l1_m = 0.050;  ///< height of the θ2 joint above the base plane (not in the paper)
  double l2_m = 0.040;  ///< L0: palm to proximal joint
  double l3_m = 0.056;  ///< L1 + L2: proximal + intermediate phalanges
  double l4_m = 0.028;  ///< L3: distal phalanx
  Eigen::Vector3d base_m = Eigen::Vector3d::Zero();            ///< the θ1 axis on the base plane, world
  /// The base frame's orientation in the world as a rotation vector (axis · angle); zero: the θ1
  /// axis is the world's z. A system calibration (domain/README.md §8.2) estimates its tilt.
  Eigen::Vector3d base_rotation_rad = Eigen::Vector3d::Zero();
  Eigen::Vector3d joint_offset_rad = Eigen::Vector3d::Zero();  ///< θ = q + offset

  /// R_base (base → world) from base_rotation_rad; exactly the identity for a zero vector.
  Eigen::Matrix3d baseRotation() const;
};

struct JointLimits {
  Eigen::Vector3d min_rad{-1.3, -1.0, -2.6};
  Eigen::Vector3d max_rad{1.3, 1.5, 1.0};
  Eigen::Vector3d max_speed_rad_s{3.0, 3.0, 3.0};

  bool contains(const Eigen::Vector3d& q, double tolerance = 1e-12) const;
  Eigen::Vector3d clamp(const Eigen::Vector3d& q) const;
  Eigen::Vector3d clampSpeed(const Eigen::Vector3d& v) const;
};

enum class Elbow { Up, Down };

struct IkSolution {
  std::optional<Eigen::Vector3d> joints_rad;  ///< readings q; empty when unreachable
  std::string reason;                          ///< why not, when empty
  bool ok() const { return joints_rad.has_value(); }
};

class FingerKinematics {
 public:
  FingerKinematics() = default;
  FingerKinematics(const FingerGeometry& g, const JointLimits& l) : g_(g), limits_(l) {}

  const FingerGeometry& geometry() const { return g_; }
  const JointLimits& limits() const { return limits_; }

  /// Fingertip (world) for joint readings q: base_m + R_base · local(q + offset).
  Eigen::Vector3d forward(const Eigen::Vector3d& q) const;
  /// ∂tip/∂q, analytic (R_base · ∂local/∂θ).
  Eigen::Matrix3d jacobian(const Eigen::Vector3d& q) const;
  /// One elbow's solution (the corrected closed form of paper eqs. 1–3, domain/README.md §1.4)
  /// for the target in the base frame, R_baseᵀ (tip − base_m); joint limits are not applied.
  IkSolution inverse(const Eigen::Vector3d& tip, Elbow elbow) const;
  /// The solution within joint limits nearest to `current` (either elbow, or only `elbow`).
  IkSolution inverseNearest(const Eigen::Vector3d& tip, const Eigen::Vector3d& current,
                            std::optional<Elbow> elbow = std::nullopt) const;

 private:
  FingerGeometry g_;
  JointLimits limits_;
};

}  // namespace rhecs

namespace rhecs {
/// Finger geometry files (units in the keys; every key optional, defaults are Table 2's):
///   l1_m: 0.05            # height of the θ2 joint above the base plane
///   l2_m: 0.040           # palm to proximal joint (L0)
///   l3_m: 0.056           # proximal + intermediate (L1 + L2)
///   l4_m: 0.028           # distal (L3)
///   base_m: [0, 0, 0]
///   base_rotation_rad: [0, 0, 0]   # the base frame's rotation vector (axis · angle) in the world
///   joint_offset_rad: [0, 0, 0]
///   joint_min_rad: [-1.3, -1.0, -2.6]
///   joint_max_rad: [1.3, 1.5, 1.0]
///   max_speed_rad_s: [3, 3, 3]
/// Throws std::runtime_error naming the file, line and key on any problem.
FingerKinematics fingerKinematicsFromYaml(const std::string& text, const std::string& display_name);
FingerKinematics loadFingerKinematics(const std::string& path);
std::string fingerKinematicsToYaml(const FingerKinematics& finger);
}  // namespace rhecs
