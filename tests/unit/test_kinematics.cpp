// Finger kinematics: FK∘IK = identity (with l3 ≠ l4, both elbows), unreachable cases, the
// Jacobian against central differences.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "numeric.hpp"
#include "rhecs/domain/finger_kinematics.hpp"

using namespace rhecs;

namespace {
std::mt19937_64 rng(2026);
double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); }

FingerKinematics finger(Eigen::Vector3d offsets = Eigen::Vector3d::Zero()) {
  FingerGeometry g;  // paper defaults: l3 = 2 l4, so the paper's typos would show
  g.base_m = {0.01, -0.02, 0.005};
  g.joint_offset_rad = offsets;
  return FingerKinematics(g, JointLimits{});
}
double angleDiff(double a, double b) { return std::remainder(a - b, 2 * M_PI); }
}  // namespace

TEST(FingerKinematics, DefaultsAreTable2WithL3TwiceL4) {
  FingerGeometry g;
  EXPECT_DOUBLE_EQ(g.l2_m, 0.040);
  EXPECT_DOUBLE_EQ(g.l3_m, 0.056);
  EXPECT_DOUBLE_EQ(g.l4_m, 0.028);
}

TEST(FingerKinematics, ForwardOfInverseIsTheIdentityForBothElbows) {
  const FingerKinematics k = finger({0.004, -0.006, 0.003});
  int solved[2] = {0, 0};
  for (int i = 0; i < 5000; ++i) {
    const Eigen::Vector3d q(uniform(-3, 3), uniform(-3, 3), uniform(-3, 3));
    const Eigen::Vector3d tip = k.forward(q);
    const Eigen::Vector3d p = tip - k.geometry().base_m;
    // Skip the measure-zero neighbourhoods where the solution is ill-conditioned by nature.
    const double a = std::hypot(p.x(), p.y()) - k.geometry().l2_m, b = p.z() - k.geometry().l1_m;
    const double rho = std::hypot(a, b);
    if (std::hypot(p.x(), p.y()) < 1e-3 || rho < 0.029 || rho > 0.0835) continue;
    // The tip is behind the θ1 axis when R < 0: then θ1 + π with R > 0 reaches it; IK picks R ≥ 0.
    for (Elbow e : {Elbow::Up, Elbow::Down}) {
      IkSolution s = k.inverse(tip, e);
      ASSERT_TRUE(s.ok()) << s.reason;
      ASSERT_TRUE(s.joints_rad->allFinite());
      EXPECT_LT((k.forward(*s.joints_rad) - tip).norm(), 1e-9);
      ++solved[e == Elbow::Up];
    }
    // One of the two solutions is the q we started from (when R > 0).
    const double R = k.geometry().l2_m + k.geometry().l3_m * std::cos(q[1] + k.geometry().joint_offset_rad[1]) +
                     k.geometry().l4_m * std::cos(q[2] + k.geometry().joint_offset_rad[2]);
    if (R > 1e-3) {
      double best = 1e9;
      for (Elbow e : {Elbow::Up, Elbow::Down}) {
        const Eigen::Vector3d s = *k.inverse(tip, e).joints_rad;
        best = std::min(best, std::abs(angleDiff(s[0], q[0])) + std::abs(angleDiff(s[1], q[1])) + std::abs(angleDiff(s[2], q[2])));
      }
      EXPECT_LT(best, 1e-7);
    }
  }
  EXPECT_GT(solved[0], 1000);
  EXPECT_GT(solved[1], 1000);
}

TEST(FingerKinematics, TheElbowsAreDistinct) {
  const FingerKinematics k = finger();
  const Eigen::Vector3d tip = k.forward({0.2, 0.6, -0.9});
  const Eigen::Vector3d up = *k.inverse(tip, Elbow::Up).joints_rad, down = *k.inverse(tip, Elbow::Down).joints_rad;
  EXPECT_GT(up[1], down[1]);  // elbow up lifts the first link more
  EXPECT_NEAR(up[0], down[0], 1e-12);
}

TEST(FingerKinematics, UnreachableAndSingularTargetsAreClearNeverNaN) {
  const FingerKinematics k = finger();
  const Eigen::Vector3d base = k.geometry().base_m;
  const double l1 = k.geometry().l1_m, l2 = k.geometry().l2_m;
  struct Case {
    Eigen::Vector3d tip;
    const char* reason;
  } cases[] = {
      {base + Eigen::Vector3d(l2 + 0.09, 0, l1), "outside the reach [28 mm, 84 mm]"},  // too far
      {base + Eigen::Vector3d(l2 + 0.01, 0, l1), "outside the reach"},                  // too close (ρ < l3 − l4)
      {base + Eigen::Vector3d(0, 0, 0.05), "on the θ1 axis"},
      {base + Eigen::Vector3d(l2, 0, l1), "at the θ2 joint"},
      {Eigen::Vector3d(NAN, 0, 0), "not a finite point"},
  };
  for (const Case& c : cases)
    for (Elbow e : {Elbow::Up, Elbow::Down}) {
      IkSolution s = k.inverse(c.tip, e);
      EXPECT_FALSE(s.ok());
      EXPECT_NE(s.reason.find(c.reason), std::string::npos) << s.reason;
    }
}

TEST(FingerKinematics, PrecisionNearTheReachBoundary) {
  const FingerKinematics k = finger();
  const double l1 = k.geometry().l1_m, l2 = k.geometry().l2_m, reach = k.geometry().l3_m + k.geometry().l4_m;
  // Stretched: ρ = reach (1 − ε). acos near 1 amplifies rounding as 1/sqrt(ε); the position
  // error stays far below a micrometre down to ε = 1e-12, and exactly at the boundary.
  for (double eps : {1e-6, 1e-9, 1e-12, 0.0}) {
    const Eigen::Vector3d tip = k.geometry().base_m + Eigen::Vector3d(l2 + reach * (1 - eps) * 0.8, 0, l1 + reach * (1 - eps) * 0.6);
    for (Elbow e : {Elbow::Up, Elbow::Down}) {
      IkSolution s = k.inverse(tip, e);
      ASSERT_TRUE(s.ok()) << eps << " " << s.reason;
      EXPECT_LT((k.forward(*s.joints_rad) - tip).norm(), 1e-7) << eps;
    }
  }
  // Folded: ρ = l3 − l4 exactly.
  const double folded = k.geometry().l3_m - k.geometry().l4_m;
  const Eigen::Vector3d tip = k.geometry().base_m + Eigen::Vector3d(l2 + folded, 0, l1);
  IkSolution s = k.inverse(tip, Elbow::Up);
  ASSERT_TRUE(s.ok()) << s.reason;
  EXPECT_LT((k.forward(*s.joints_rad) - tip).norm(), 1e-7);
}

TEST(FingerKinematics, NearestSolutionRespectsJointLimits) {
  const FingerKinematics k = finger();
  const Eigen::Vector3d q(0.1, 0.5, -1.2);  // within the default limits
  ASSERT_TRUE(k.limits().contains(q));
  const Eigen::Vector3d tip = k.forward(q);
  IkSolution s = k.inverseNearest(tip, q + Eigen::Vector3d(0.01, 0.01, 0.01));
  ASSERT_TRUE(s.ok()) << s.reason;
  EXPECT_LT((*s.joints_rad - q).norm(), 1e-9);
  // A tip behind the base needs θ1 ≈ π: outside the θ1 limit, so reported, not commanded.
  const Eigen::Vector3d behind = k.geometry().base_m + Eigen::Vector3d(-0.1, 0.0, 0.05);
  IkSolution b = k.inverseNearest(behind, q);
  EXPECT_FALSE(b.ok());
  EXPECT_NE(b.reason.find("outside the joint limits"), std::string::npos) << b.reason;
}

TEST(FingerKinematics, JacobianMatchesCentralDifferences) {
  const FingerKinematics k = finger({0.01, 0.02, -0.01});
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3d q(uniform(-1.3, 1.3), uniform(-1, 1.5), uniform(-2.6, 1));
    const Eigen::Matrix3d J = k.jacobian(q);
    const auto numeric = test::centralDifferences<3>([&](const Eigen::Vector3d& x) { return k.forward(x); }, q);
    EXPECT_LT((J - numeric).norm() / J.norm(), 1e-6);
  }
}

TEST(JointLimits, ClampKeepsEveryValueWithinLimits) {
  JointLimits l;
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector3d q(uniform(-10, 10), uniform(-10, 10), uniform(-10, 10));
    EXPECT_TRUE(l.contains(l.clamp(q), 0.0));
    const Eigen::Vector3d v = l.clampSpeed(q);
    EXPECT_TRUE((v.cwiseAbs().array() <= l.max_speed_rad_s.array()).all());
  }
}

TEST(FingerKinematics, GeometryFileRoundTripAndErrors) {
  FingerGeometry g;
  g.l1_m = 0.061;
  g.l3_m = 0.05;
  g.joint_offset_rad = {0.01, -0.02, 0.003};
  JointLimits l;
  l.max_speed_rad_s = {1, 2, 3};
  const FingerKinematics f(g, l);
  const FingerKinematics back = fingerKinematicsFromYaml(fingerKinematicsToYaml(f), "f.yaml");
  const Eigen::Vector3d q(0.2, 0.4, -0.8);
  EXPECT_LT((back.forward(q) - f.forward(q)).norm(), 1e-15);
  EXPECT_EQ(back.limits().max_speed_rad_s, l.max_speed_rad_s);
  // An empty file is the paper's Table 2.
  EXPECT_DOUBLE_EQ(fingerKinematicsFromYaml("", "f.yaml").geometry().l3_m, 0.056);
  auto expectError = [](const std::string& text, const std::string& fragment) {
    try {
      fingerKinematicsFromYaml(text, "f.yaml");
      ADD_FAILURE() << "no error for " << text;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expectError("l3_m: 0.05\nl4: 0.02\n", "f.yaml:2:1: l4: unknown key");
  expectError("l3_m: long\n", "f.yaml:1:7: l3_m: expected a number");
  expectError("base_m: [0, 0]\n", "base_m: expected a list of 3 numbers");
  expectError("l4_m: -0.01\n", "link lengths must be positive");
  expectError("joint_min_rad: [2, 0, 0]\n", "joint_min_rad must be below joint_max_rad");
}

namespace {
/// The test finger with its base frame tilted and turned (domain/README.md §1.2).
FingerKinematics rotatedFinger() {
  FingerGeometry g = finger({0.004, -0.006, 0.003}).geometry();
  g.base_rotation_rad = {0.03, -0.02, 0.4};
  return FingerKinematics(g, JointLimits{});
}
}  // namespace

TEST(FingerKinematics, RotatedBaseIsTheLocalArmRotatedAndMoved) {
  const FingerKinematics k = rotatedFinger();
  FingerGeometry local = k.geometry();
  local.base_m.setZero(), local.base_rotation_rad.setZero();
  const FingerKinematics unrotated(local, JointLimits{});
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(k.geometry().base_rotation_rad.norm(), k.geometry().base_rotation_rad.normalized()).toRotationMatrix();
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d q(uniform(-1.3, 1.3), uniform(-1, 1.5), uniform(-2.6, 1));
    EXPECT_LT((k.forward(q) - (k.geometry().base_m + R * unrotated.forward(q))).norm(), 1e-15);
  }
  // Zero rotation: exactly the paper's formulas (no product with the identity).
  const FingerKinematics plain = finger({0.004, -0.006, 0.003});
  const Eigen::Vector3d q(0.3, 0.2, -0.7), t = q + plain.geometry().joint_offset_rad;
  const FingerGeometry& g = plain.geometry();
  const double Rr = g.l2_m + g.l3_m * std::cos(t[1]) + g.l4_m * std::cos(t[2]);
  EXPECT_EQ(plain.forward(q), g.base_m + Eigen::Vector3d(Rr * std::cos(t[0]), Rr * std::sin(t[0]),
                                                         g.l1_m + g.l3_m * std::sin(t[1]) + g.l4_m * std::sin(t[2])));
  EXPECT_EQ(FingerGeometry{}.baseRotation(), Eigen::Matrix3d::Identity());
}

TEST(FingerKinematics, RotatedBaseForwardOfInverseIsTheIdentity) {
  const FingerKinematics k = rotatedFinger();
  int solved = 0;
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d q(uniform(-1.3, 1.3), uniform(-1, 1.5), uniform(-2.6, 1));
    const Eigen::Vector3d tip = k.forward(q);
    const IkSolution s = k.inverseNearest(tip, q);
    if (!s.ok()) continue;  // the other elbow's solution outside the limits, and q's near a singularity
    EXPECT_LT((k.forward(*s.joints_rad) - tip).norm(), 1e-9);
    if ((*s.joints_rad - q).norm() < 1e-7) ++solved;
  }
  EXPECT_GT(solved, 1800);
}

TEST(FingerKinematics, RotatedBaseJacobianMatchesCentralDifferences) {
  const FingerKinematics k = rotatedFinger();
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector3d q(uniform(-1.3, 1.3), uniform(-1, 1.5), uniform(-2.6, 1));
    const Eigen::Matrix3d numeric = test::centralDifferences<3>([&](const Eigen::Vector3d& x) { return k.forward(x); }, q);
    EXPECT_LT((k.jacobian(q) - numeric).norm(), 1e-8);
  }
}

TEST(FingerKinematics, BaseRotationInTheFingerFile) {
  const FingerKinematics k = rotatedFinger();
  const std::string yaml = fingerKinematicsToYaml(k);
  EXPECT_NE(yaml.find("base_rotation_rad: [0.029999999999999999, -0.02, 0.40000000000000002]"), std::string::npos) << yaml;
  const FingerKinematics back = fingerKinematicsFromYaml(yaml, "f.yaml");
  EXPECT_EQ(back.geometry().base_rotation_rad, k.geometry().base_rotation_rad);
  EXPECT_EQ(fingerKinematicsFromYaml("base_rotation_rad: [0, 0.1, 0]\n", "f.yaml").geometry().base_rotation_rad,
            Eigen::Vector3d(0, 0.1, 0));
}
