// The camera model against independent truths: OpenCV's projectPoints, round trips, central
// differences, rotation algebra.
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <random>

#include "numeric.hpp"
#include "rhecs/domain/camera_model.hpp"
#include "rhecs/domain/stereo_rig.hpp"
#include "rhecs/domain/triangulation.hpp"

using namespace rhecs;

namespace {
std::mt19937_64 rng(12345);
double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); }

CameraModel defaultCamera(double kappa = 1200.0) {
  TsaiIntrinsics k = DefaultRig::intrinsics();
  k.kappa_per_m2 = kappa;
  k.scale_x = 1.02;  // not 1, so that sx is exercised
  return CameraModel(k, DefaultRig::head(0).cameraPose(0.05, -0.03));
}

/// The camera's pose in OpenCV's convention, x_c = R_cv x_w + t: R_cv = Rᵀ, t = T.
std::pair<cv::Vec3d, cv::Vec3d> openCvPose(const CameraModel& cam) {
  cv::Matx33d Rcv;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) Rcv(r, c) = cam.pose().R(c, r);
  cv::Vec3d rvec, tvec(cam.pose().T.x(), cam.pose().T.y(), cam.pose().T.z());
  cv::Rodrigues(Rcv, rvec);
  return {rvec, tvec};
}

/// A world point that images inside the frame of `cam`, 0.5–1.2 m in front.
Eigen::Vector3d pointInView(const CameraModel& cam) {
  const Eigen::Vector2d px(uniform(5, 635), uniform(5, 475));
  const Ray ray = cam.backProject(px);
  return ray.origin + uniform(0.5, 1.2) * ray.direction;
}
}  // namespace

TEST(PaperRotation, IsARotationAndMatchesThePrintedMatrices) {
  for (int i = 0; i < 1000; ++i) {
    const double tx = uniform(-3, 3), ty = uniform(-1.5, 1.5), tz = uniform(-3, 3);
    const Eigen::Matrix3d R = paperRotation(tx, ty, tz);
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-14);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-14);
    EXPECT_LT((paperAngles(R) - Eigen::Vector3d(tx, ty, tz)).norm(), 1e-12);
  }
  // Rx as printed in the paper: [1 0 0; 0 c s; 0 −s c].
  const double a = 0.3;
  Eigen::Matrix3d Rx;
  Rx << 1, 0, 0, 0, std::cos(a), std::sin(a), 0, -std::sin(a), std::cos(a);
  EXPECT_LT((paperRotation(a, 0, 0) - Rx).norm(), 1e-15);
}

TEST(CameraPose, Equation4ConventionIsRowVectorTimesRPlusT) {
  CameraPose p;
  p.R = paperRotation(0.2, -0.4, 0.7);
  p.T = {0.1, -0.2, 0.9};
  CameraModel cam(TsaiIntrinsics{}, p);
  const Eigen::Vector3d xw(0.3, 0.5, -0.2);
  const Eigen::RowVector3d row = xw.transpose() * p.R + p.T.transpose();  // [xc yc zc] = [xw yw zw] R + T
  EXPECT_LT((cam.toCamera(xw) - row.transpose()).norm(), 1e-15);
  EXPECT_LT(cam.toCamera(p.centre()).norm(), 1e-15);  // the optical centre is the camera origin
}

TEST(CameraModel, ProjectionMatchesOpenCvWithoutDistortion) {
  const CameraModel cam = defaultCamera(0.0);
  const TsaiIntrinsics& k = cam.intrinsics();
  cv::Matx33d K(k.focalX_px(), 0, k.centre_x_px, 0, k.focalY_px(), k.centre_y_px, 0, 0, 1);
  const auto [rvec, tvec] = openCvPose(cam);
  std::vector<cv::Point3d> world;
  std::vector<Eigen::Vector2d> ours;
  for (int i = 0; i < 500; ++i) {
    Eigen::Vector3d p = pointInView(cam);
    world.emplace_back(p.x(), p.y(), p.z());
    ours.push_back(*cam.projectPoint(p));
  }
  std::vector<cv::Point2d> theirs;
  cv::projectPoints(world, rvec, tvec, K, cv::noArray(), theirs);
  for (std::size_t i = 0; i < world.size(); ++i) {
    EXPECT_NEAR(ours[i].x(), theirs[i].x, 1e-9);
    EXPECT_NEAR(ours[i].y(), theirs[i].y, 1e-9);
  }
}

TEST(CameraModel, ProjectionMatchesOpenCvWithTheSeriesEquivalentDistortion) {
  // Tsai's model is the inverse map (Xu = Xd (1 + q rd²)); inverting the series,
  // rd = ru (1 − q ru² + 3 q² ru⁴ − 12 q³ ru⁶ + …), which is OpenCV's radial model on
  // normalised coordinates with k1 = −q f², k2 = 3 q² f⁴, k3 = −12 q³ f⁶. The next term,
  // 55 q⁴ ru⁹, is < 1e-4 px at the image corners for q = 1200.
  const CameraModel cam = defaultCamera(1200.0);
  const TsaiIntrinsics& k = cam.intrinsics();
  const double q = k.kappa_per_m2, f = k.focal_m;
  cv::Matx33d K(k.focalX_px(), 0, k.centre_x_px, 0, k.focalY_px(), k.centre_y_px, 0, 0, 1);
  std::vector<double> dist = {-q * f * f, 3 * q * q * std::pow(f, 4), 0, 0, -12 * q * q * q * std::pow(f, 6)};
  const auto [rvec, tvec] = openCvPose(cam);
  std::vector<cv::Point3d> world;
  for (int i = 0; i < 500; ++i) {
    Eigen::Vector3d p = pointInView(cam);
    world.emplace_back(p.x(), p.y(), p.z());
  }
  std::vector<cv::Point2d> theirs;
  cv::projectPoints(world, rvec, tvec, K, dist, theirs);
  for (std::size_t i = 0; i < world.size(); ++i) {
    Eigen::Vector2d ours = *cam.projectPoint({world[i].x, world[i].y, world[i].z});
    EXPECT_NEAR(ours.x(), theirs[i].x, 1e-3);
    EXPECT_NEAR(ours.y(), theirs[i].y, 1e-3);
  }
}

TEST(CameraModel, DistortionRoundTripOverTheWholeImage) {
  for (double q : {1200.0, -1200.0, 5000.0}) {
    const CameraModel cam = defaultCamera(q);
    double worst = 0;
    for (double v = 0; v <= 480; v += 4)
      for (double u = 0; u <= 640; u += 4) {
        const Eigen::Vector2d px(u, v);
        const Eigen::Vector2d xu = undistortSensor(cam.pixelToSensor(px), q);
        auto xd = distortSensor(xu, q);
        ASSERT_TRUE(xd.has_value());
        worst = std::max(worst, (cam.sensorToPixel(*xd) - px).norm());
      }
    EXPECT_LT(worst, 1e-6) << "q = " << q;
  }
}

TEST(CameraModel, DistortionWithoutAnInverseIsReportedNotNaN) {
  // q < 0: ru = rd (1 + q rd²) peaks at rd = 1/sqrt(−3q); beyond that no distorted point exists.
  const double q = -1200.0, peak = (2.0 / 3.0) / std::sqrt(3.0 * 1200.0);
  EXPECT_FALSE(distortSensor({peak * 1.01, 0}, q).has_value());
  EXPECT_TRUE(distortSensor({peak * 0.99, 0}, q).has_value());
}

TEST(CameraModel, BackProjectionIsTheInverseOfProjection) {
  const CameraModel cam = defaultCamera();
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d p = pointInView(cam);
    const Eigen::Vector2d px = *cam.projectPoint(p);
    const Ray ray = cam.backProject(px);
    const Eigen::Vector3d w = p - ray.origin;
    EXPECT_LT((w - w.dot(ray.direction) * ray.direction).norm(), 1e-9);  // the point is on the ray
    EXPECT_GT(w.dot(ray.direction), 0);
    EXPECT_NEAR(ray.direction.norm(), 1.0, 1e-15);
  }
  EXPECT_FALSE(cam.projectPoint(cam.pose().centre() - cam.backProject({320, 240}).direction).has_value());  // behind
}

TEST(CameraModel, ImageJacobianMatchesCentralDifferences) {
  const CameraModel cam = defaultCamera();
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d p = pointInView(cam);
    const Eigen::Matrix<double, 2, 3> J = cam.imageJacobian(p);
    const auto numeric = test::centralDifferences<2>([&](const Eigen::Vector3d& x) { return *cam.projectPoint(x); }, p);
    EXPECT_LT((J - numeric).norm() / J.norm(), 1e-6);
  }
}

TEST(PanTiltHead, IsARotationIdentityAtZeroAndKeepsItsAxes) {
  const PanTiltHead head = DefaultRig::head(1);
  const Eigen::Isometry3d zero = head.tiltedToWorld(0, 0);
  EXPECT_LT((zero.matrix() - head.head_to_world.matrix()).norm(), 1e-15);
  for (int i = 0; i < 500; ++i) {
    const double pan = uniform(-3, 3), tilt = uniform(-1.5, 1.5);
    const Eigen::Matrix3d R = head.cameraPose(pan, tilt).R;
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-14);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-14);
    // A point on the pan axis (the head's z through its centre) stays on it whatever the pan.
    const Eigen::Vector3d on_pan_axis = head.head_to_world * Eigen::Vector3d(0, 0, uniform(-1, 1));
    const Eigen::Vector3d in_panned = head.tiltedToWorld(pan, 0).inverse() * on_pan_axis;
    EXPECT_LT(in_panned.head<2>().norm(), 1e-14);
    // A point on the tilt axis (the panned frame's y) stays on it whatever the tilt.
    const Eigen::Vector3d on_tilt_axis = head.tiltedToWorld(pan, 0) * Eigen::Vector3d(0, uniform(-1, 1), 0);
    const Eigen::Vector3d in_tilted = head.tiltedToWorld(pan, tilt).inverse() * on_tilt_axis;
    EXPECT_NEAR(in_tilted.x(), 0, 1e-14);
    EXPECT_NEAR(in_tilted.z(), 0, 1e-14);
  }
}

TEST(PanTiltHead, ZeroAnglesGiveTheStaticPoseAndPositiveTiltLooksDown) {
  const PanTiltHead head = DefaultRig::head(0);
  const CameraModel cam(DefaultRig::intrinsics(), head.cameraPose(0, 0));
  // The head faces the workspace centre: it images at the image centre.
  const Eigen::Vector2d c = *cam.projectPoint(DefaultRig::workspaceCentre());
  EXPECT_NEAR(c.x(), 320, 1e-9);
  EXPECT_NEAR(c.y(), 240, 1e-9);
  const CameraModel tilted(DefaultRig::intrinsics(), head.cameraPose(0, 0.05));
  EXPECT_LT(tilted.projectPoint(DefaultRig::workspaceCentre())->y(), 240 - 40);  // looking down: the point rises
  const CameraModel panned(DefaultRig::intrinsics(), head.cameraPose(0.05, 0));
  EXPECT_GT(panned.projectPoint(DefaultRig::workspaceCentre())->x(), 320 + 40);  // panning left: the point moves right
}

TEST(DefaultRig, GeometryIsThePapers) {
  const StereoRig rig = DefaultRig::rig();
  const Eigen::Vector3d c0 = rig.camera[0].pose().centre(), c1 = rig.camera[1].pose().centre();
  EXPECT_NEAR((c1 - c0).norm(), 0.30, 1e-12);
  EXPECT_NEAR(c0.x() - DefaultRig::workspaceCentre().x(), 0.90, 1e-12);
  EXPECT_NEAR(rig.camera[0].intrinsics().focalY_px(), 1066.67, 0.01);
  EXPECT_LT(c0.y(), 0);  // camera 1 is the left one
  // The workspace centre is seen by both; a point to the world's +y moves right in both images.
  auto g = rig.observe(DefaultRig::workspaceCentre()), g2 = rig.observe(DefaultRig::workspaceCentre() + Eigen::Vector3d(0, 0.01, 0));
  ASSERT_TRUE(g && g2);
  EXPECT_GT((*g2)[0], (*g)[0]);
  EXPECT_GT((*g2)[2], (*g)[2]);
}

namespace {
/// The camera with OpenCV's lens: coefficients of the order a calibrateCamera gives a real
/// webcam (opencv-doc's left01..14: k1 ≈ −0.28, k2 ≈ 0.07), tangential terms not zero.
CameraModel openCvCamera() {
  TsaiIntrinsics k = defaultCamera().intrinsics();
  k.lens = LensModel::OpenCv;
  k.kappa_per_m2 = 0;
  k.opencv = {-0.28, 0.07, 0.0012, -0.0008, 0.01};
  return CameraModel(k, defaultCamera().pose());
}
}  // namespace

TEST(CameraModel, AnOpenCvLensProjectsAsCvProjectPoints) {
  const CameraModel cam = openCvCamera();
  const TsaiIntrinsics& k = cam.intrinsics();
  cv::Matx33d K(k.focalX_px(), 0, k.centre_x_px, 0, k.focalY_px(), k.centre_y_px, 0, 0, 1);
  const std::vector<double> dist = {k.opencv.k1, k.opencv.k2, k.opencv.p1, k.opencv.p2, k.opencv.k3};
  const auto [rvec, tvec] = openCvPose(cam);
  std::vector<cv::Point3d> world;
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3d p = pointInView(cam);
    world.emplace_back(p.x(), p.y(), p.z());
  }
  std::vector<cv::Point2d> theirs;
  cv::projectPoints(world, rvec, tvec, K, dist, theirs);
  for (std::size_t i = 0; i < world.size(); ++i) {
    const Eigen::Vector2d ours = *cam.projectPoint({world[i].x, world[i].y, world[i].z});
    EXPECT_NEAR(ours.x(), theirs[i].x, 1e-9);
    EXPECT_NEAR(ours.y(), theirs[i].y, 1e-9);
  }
}

TEST(CameraModel, AnOpenCvLensUndistortsAsCvUndistortPointsAndRoundTrips) {
  const CameraModel cam = openCvCamera();
  const TsaiIntrinsics& k = cam.intrinsics();
  cv::Matx33d K(k.focalX_px(), 0, k.centre_x_px, 0, k.focalY_px(), k.centre_y_px, 0, 0, 1);
  const std::vector<double> dist = {k.opencv.k1, k.opencv.k2, k.opencv.p1, k.opencv.p2, k.opencv.k3};
  std::vector<cv::Point2d> pixels, normalised;
  for (double v = 0; v <= 480; v += 8)
    for (double u = 0; u <= 640; u += 8) pixels.emplace_back(u, v);
  // OpenCV's iteration run to convergence (its default stops after 5 steps).
  cv::undistortPoints(pixels, normalised, K, dist, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 1000, 1e-15));
  double worst_px = 0;
  for (std::size_t i = 0; i < pixels.size(); ++i) {
    const Eigen::Vector2d px(pixels[i].x, pixels[i].y);
    const auto xu = cam.undistortPixel(px);
    ASSERT_TRUE(xu.has_value()) << px.transpose();
    EXPECT_LT((*xu / k.focal_m - Eigen::Vector2d(normalised[i].x, normalised[i].y)).norm(), 1e-9) << px.transpose();
    worst_px = std::max(worst_px, (cam.sensorToPixel(*cam.distort(*xu)) - px).norm());
  }
  EXPECT_LT(worst_px, 1e-9);
}

TEST(CameraModel, AnOpenCvLensImageJacobianMatchesCentralDifferences) {
  const CameraModel cam = openCvCamera();
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d p = pointInView(cam);
    const auto numeric = test::centralDifferences<2>([&](const Eigen::Vector3d& x) { return *cam.projectPoint(x); }, p);
    EXPECT_LT((cam.imageJacobian(p) - numeric).norm() / numeric.norm(), 1e-6);
  }
}

TEST(CameraModel, TheSameSceneThroughEitherLensModelGivesTheSamePoints) {
  // The true rig is Tsai's (q = 1200); the same rig described by OpenCV's model with the series
  // of q (k1 = −q f², k2 = 3 q² f⁴, k3 = −12 q³ f⁶; its truncation ≤ 3e-4 px, at the corners).
  // Triangulated through either description, the points are the same to what that difference
  // makes at 1 m: 3e-4 px ≈ 0.3 µm laterally, 1 µm in depth.
  const StereoRig tsai = DefaultRig::rig();
  StereoRig series = tsai;
  for (int i = 0; i < 2; ++i) {
    TsaiIntrinsics k = tsai.camera[i].intrinsics();
    const double q = k.kappa_per_m2, f2 = k.focal_m * k.focal_m;
    k.lens = LensModel::OpenCv;
    k.kappa_per_m2 = 0;
    k.opencv = {-q * f2, 3 * q * q * f2 * f2, 0, 0, -12 * q * q * q * f2 * f2 * f2};
    series.camera[i] = CameraModel(k, tsai.camera[i].pose());
  }
  double worst_tsai_m = 0, worst_series_m = 0;
  for (int n = 0; n < 500; ++n) {
    const Eigen::Vector3d p = DefaultRig::workspaceCentre() + Eigen::Vector3d(uniform(-0.1, 0.1), uniform(-0.1, 0.1), uniform(-0.05, 0.1));
    const auto seen = tsai.observe(p);
    ASSERT_TRUE(seen.has_value());
    auto through = [&](const StereoRig& rig) {
      return *triangulateMidpoint(rig.camera[0].backProject(seen->head<2>()), rig.camera[1].backProject(seen->tail<2>())).point_m;
    };
    worst_tsai_m = std::max(worst_tsai_m, (through(tsai) - p).norm());
    worst_series_m = std::max(worst_series_m, (through(series) - p).norm());
  }
  EXPECT_LT(worst_tsai_m, 1e-9);
  EXPECT_LT(worst_series_m, 1e-6);
  EXPECT_GT(worst_series_m, worst_tsai_m);  // the series is an approximation, and shows
}
