// Triangulation against exact geometry, OpenCV's DLT, and first-order error propagation.
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <random>

#include "dlt.hpp"
#include "rhecs/domain/stereo_rig.hpp"
#include "rhecs/domain/triangulation.hpp"

using namespace rhecs;

namespace {
std::mt19937_64 rng(99);

Eigen::Vector3d workspacePoint() {
  std::uniform_real_distribution<double> d(-0.06, 0.06);
  return DefaultRig::workspaceCentre() + Eigen::Vector3d(d(rng), d(rng), d(rng));
}
/// Distorted pixel → undistorted sensor coordinates, as the undistort stage will.
Eigen::Vector2d sensorOf(const CameraModel& cam, const Eigen::Vector2d& px) {
  return undistortSensor(cam.pixelToSensor(px), cam.intrinsics().kappa_per_m2);
}
}  // namespace

TEST(Triangulation, ExactPixelsThroughTheExactRigGiveThePoint) {
  const StereoRig rig = DefaultRig::rig();
  const Eigen::Matrix3d E = essentialMatrix(rig);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector3d p = workspacePoint();
    const Eigen::Vector4d g = *rig.observe(p);
    const Eigen::Vector2d s1 = sensorOf(rig.camera[0], g.head<2>()), s2 = sensorOf(rig.camera[1], g.tail<2>());
    const Triangulated mid = triangulateMidpoint(rig.camera[0].rayThroughSensor(s1), rig.camera[1].rayThroughSensor(s2));
    const Triangulated opt = triangulateOptimal(rig, s1, s2);
    ASSERT_TRUE(mid.ok() && opt.ok());
    EXPECT_LT((*mid.point_m - p).norm(), 1e-9);
    EXPECT_LT((*opt.point_m - p).norm(), 1e-9);
    EXPECT_LT(mid.quality, 1e-9);  // the rays meet
    EXPECT_LT(opt.quality, 1e-6);  // nothing to correct
    const double f = rig.camera[0].intrinsics().focal_m;
    const Eigen::Vector3d x1(s1.x() / f, s1.y() / f, 1), x2(s2.x() / f, s2.y() / f, 1);
    EXPECT_NEAR(x1.dot(E * x2), 0, 1e-12);  // the epipolar constraint
  }
}

TEST(Triangulation, MidpointAndRhecsDltAgreeWithOpenCvDlt) {
  const StereoRig rig = DefaultRig::rig();
  // OpenCV's projection matrices in normalised coordinates: P = [R_cv | t] with R_cv = Rᵀ; 300
  // points through cv::triangulatePoints at once, against the midpoint and against
  // geometry.triangulate_dlt's own DLT (which must be OpenCV's, to rounding).
  const cv::Matx34d P[2] = {geometry::normalisedProjection(rig.camera[0]), geometry::normalisedProjection(rig.camera[1])};
  const geometry::DltTriangulation rhecs_dlt(rig);
  std::normal_distribution<double> noise(0, 0.3);  // px
  for (double sigma : {0.0, 1.0}) {
    std::vector<cv::Point2d> a, b;
    std::vector<Eigen::Vector3d> mids, ours;
    for (int i = 0; i < 300; ++i) {
      const Eigen::Vector4d g = *rig.observe(workspacePoint()) + sigma * Eigen::Vector4d(noise(rng), noise(rng), noise(rng), noise(rng));
      const Eigen::Vector2d s1 = sensorOf(rig.camera[0], g.head<2>()), s2 = sensorOf(rig.camera[1], g.tail<2>());
      const double f = rig.camera[0].intrinsics().focal_m;
      a.emplace_back(s1.x() / f, s1.y() / f);
      b.emplace_back(s2.x() / f, s2.y() / f);
      mids.push_back(*triangulateMidpoint(rig.camera[0].rayThroughSensor(s1), rig.camera[1].rayThroughSensor(s2)).point_m);
      ours.push_back(*rhecs_dlt(s1, s2).point_m);
    }
    cv::Mat X;
    cv::triangulatePoints(P[0], P[1], a, b, X);
    for (int i = 0; i < X.cols; ++i) {
      const Eigen::Vector3d dlt(X.at<double>(0, i) / X.at<double>(3, i), X.at<double>(1, i) / X.at<double>(3, i),
                                X.at<double>(2, i) / X.at<double>(3, i));
      // Exact data: the same point. Noisy data: different criteria (algebraic vs geometric),
      // the same point to well within the error itself (~0.1 mm per 0.3 px here).
      EXPECT_LT((dlt - mids[i]).norm(), sigma == 0 ? 1e-9 : 2e-5);
      // The same algorithm: the same point to rounding (1e-12 m, a point 1 m away).
      EXPECT_LT((dlt - ours[i]).norm(), 1e-12);
    }
  }
}

TEST(Triangulation, NoisyPixelsMatchFirstOrderPropagation) {
  const StereoRig rig = DefaultRig::rig();
  const Eigen::Vector3d p = DefaultRig::workspaceCentre();
  const double sigma = 0.5;  // px, on each of u1 v1 u2 v2
  // First order: the L2 estimate has covariance σ² (JᵀJ)⁻¹, J = ∂g/∂r.
  const Eigen::Matrix<double, 4, 3> J = rig.jacobian(p);
  const Eigen::Matrix3d predicted = sigma * sigma * (J.transpose() * J).inverse();
  std::normal_distribution<double> noise(0, sigma);
  const int n = 4000;
  for (int method = 0; method < 2; ++method) {
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    std::vector<Eigen::Vector3d> errors;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector4d g = *rig.observe(p) + Eigen::Vector4d(noise(rng), noise(rng), noise(rng), noise(rng));
      const Eigen::Vector2d s1 = sensorOf(rig.camera[0], g.head<2>()), s2 = sensorOf(rig.camera[1], g.tail<2>());
      const Triangulated t = method == 0 ? triangulateOptimal(rig, s1, s2)
                                         : triangulateMidpoint(rig.camera[0].rayThroughSensor(s1), rig.camera[1].rayThroughSensor(s2));
      ASSERT_TRUE(t.ok());
      errors.push_back(*t.point_m - p);
      mean += errors.back() / n;
    }
    for (auto& e : errors) cov += (e - mean) * (e - mean).transpose() / (n - 1);
    // Per axis sd within 10 % (the sample sd's own error is 1/sqrt(2n) ≈ 1.1 %; the midpoint is
    // not the L2 optimum, but for this near-symmetric rig its first-order covariance is close).
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(std::sqrt(cov(k, k)), std::sqrt(predicted(k, k)), 0.10 * std::sqrt(predicted(k, k)))
          << (method == 0 ? "optimal" : "midpoint") << " axis " << k;
    EXPECT_LT(mean.norm(), 4 * std::sqrt(predicted.trace() / n));  // unbiased to first order
  }
  // The depth (x, towards the cameras) is the poorly determined direction, as domain/README.md §2.6 says:
  // ~2.5 mm per px at 0.9 m, against ~0.85 mm laterally.
  EXPECT_GT(predicted(0, 0), 4 * predicted(1, 1));
}

TEST(Triangulation, ParallelRaysAndPointsBehindAreErrorsNotNaN) {
  Ray a{{0, 0, 0}, {1, 0, 0}}, b{{0, 1, 0}, {1, 0, 0}};
  Triangulated t = triangulateMidpoint(a, b);
  EXPECT_FALSE(t.ok());
  EXPECT_EQ(t.reason, "the rays are parallel");
  Ray c{{0, 0, 0}, Eigen::Vector3d(1, 1, 0).normalized()}, d{{0, 1, 0}, Eigen::Vector3d(1, -1, 0).normalized()};
  EXPECT_TRUE(triangulateMidpoint(c, d).ok());
  Ray e{{0, 0, 0}, Eigen::Vector3d(-1, -1, 0).normalized()}, f{{0, 1, 0}, Eigen::Vector3d(-1, 1, 0).normalized()};
  t = triangulateMidpoint(e, f);
  EXPECT_FALSE(t.ok());
  EXPECT_EQ(t.reason, "the rays meet behind a camera");
  // The DLT on the rig, with both sensor points looking along one world direction: no point.
  const StereoRig rig = DefaultRig::rig();
  const Eigen::Vector3d along(-1, 0.05, -0.3);
  Eigen::Vector2d s[2];
  for (int c = 0; c < 2; ++c) {
    const Eigen::Vector3d in_camera = rig.camera[c].pose().R.transpose() * along;  // directions ignore T
    s[c] = rig.camera[c].intrinsics().focal_m * in_camera.head<2>() / in_camera.z();
  }
  t = geometry::DltTriangulation(rig)(s[0], s[1]);
  EXPECT_FALSE(t.ok());
  EXPECT_EQ(t.reason, "point at infinity");
}
