// Tsai's calibration (tsai_calibration.hpp; domain/README.md §8.1) against independent truths:
// a known camera that rendered the board with CameraModel, refusals of inputs that do not
// determine the camera, and OpenCV's calibrateCamera on real chessboard views.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "rhecs/domain/stereo_rig.hpp"
#include "rhecs/domain/tsai_calibration.hpp"

using namespace rhecs;

namespace {
constexpr double kPi = 3.14159265358979323846;
bool verbose() { return std::getenv("RHECS_TEST_VERBOSE") != nullptr; }

/// A 9×6 inner-corner board of 25 mm squares in the plane zw = 0.
std::vector<Eigen::Vector3d> board(int cols = 9, int rows = 6, double square_m = 0.025) {
  std::vector<Eigen::Vector3d> p;
  for (int j = 0; j < rows; ++j)
    for (int i = 0; i < cols; ++i) p.emplace_back(i * square_m, j * square_m, 0.0);
  return p;
}

const Eigen::Vector3d kBoardCentre(0.1, 0.0625, 0.0);

/// The truth: the default rig's camera with barrel distortion and its centre off the image
/// centre, so that the centre guess (320, 240) is wrong by several pixels.
TsaiIntrinsics truthIntrinsics() {
  TsaiIntrinsics k = DefaultRig::intrinsics();  // f = 8 mm, 7.5 µm, q = 1200 /m²
  k.centre_x_px = 326.5;
  k.centre_y_px = 236.25;
  return k;
}

/// A camera `distance_m` from the board centre, its axis `tilt_rad` off the board's normal
/// towards azimuth `azimuth_rad`, rolled by `roll_rad`, aimed a little off the centre.
CameraPose obliquePose(double tilt_rad, double azimuth_rad, double distance_m, double roll_rad) {
  const Eigen::Vector3d n(std::sin(tilt_rad) * std::cos(azimuth_rad), std::sin(tilt_rad) * std::sin(azimuth_rad),
                          std::cos(tilt_rad));
  const Eigen::Vector3d up(std::cos(roll_rad), std::sin(roll_rad), 0.0);
  return CameraPose::lookAt(kBoardCentre + distance_m * n, kBoardCentre + Eigen::Vector3d(0.01, -0.008, 0), up);
}

std::vector<CameraPose> truthPoses() {
  return {obliquePose(0.55, 0.0, 0.55, 0.3), obliquePose(0.65, 1.3, 0.60, -0.4), obliquePose(0.45, 2.5, 0.50, 1.2),
          obliquePose(0.70, 3.7, 0.65, 0.0), obliquePose(0.50, 5.0, 0.58, -1.0)};
}

/// The board seen by `camera`, with Gaussian pixel noise of σ = noise_px per coordinate.
TsaiView render(const CameraModel& camera, double noise_px, std::mt19937_64& rng,
                const std::vector<Eigen::Vector3d>& points = board()) {
  std::normal_distribution<double> noise(0.0, noise_px);
  TsaiView v;
  for (const auto& p : points) {
    const auto px = camera.projectPoint(p);
    EXPECT_TRUE(px && camera.inImage(*px)) << "the synthetic board leaves the image";
    v.target_m.push_back(p);
    v.pixels_px.push_back(*px + Eigen::Vector2d(noise(rng), noise(rng)));
  }
  return v;
}

TsaiCalibrationOptions knownFrom(const TsaiIntrinsics& truth) {
  TsaiCalibrationOptions o;
  o.known = truth;  // pitch, sx = 1 and size are known; f, q and the centre must not leak
  o.known.focal_m = 1.0, o.known.kappa_per_m2 = -5.0;
  o.known.centre_x_px = 0.5 * truth.width_px, o.known.centre_y_px = 0.5 * truth.height_px;
  return o;
}

double rotationError_rad(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

TsaiErrorCode codeOf(const std::vector<TsaiView>& views, const TsaiCalibrationOptions& o) {
  try {
    calibrateTsai(views, o);
  } catch (const TsaiCalibrationError& e) {
    if (verbose()) std::printf("%s\n", e.what());
    return e.code();
  }
  ADD_FAILURE() << "accepted";
  return TsaiErrorCode::InvalidInput;
}
}  // namespace

TEST(TsaiCalibration, StagesOneAndTwoAreExactOnOneNoiseFreeViewWithTheTrueCentre) {
  // The radial alignment constraint holds whatever the distortion, so with the true centre
  // stage 1 is exact, and stage 2's LM then reaches the true f, Tz and q.
  std::mt19937_64 rng(1);
  const TsaiIntrinsics truth = truthIntrinsics();
  const CameraPose pose = truthPoses()[1];
  TsaiCalibrationOptions o = knownFrom(truth);
  o.known.centre_x_px = truth.centre_x_px, o.known.centre_y_px = truth.centre_y_px;
  const TsaiViewEstimate e = tsaiSingleView(render(CameraModel(truth, pose), 0.0, rng), o);
  ASSERT_TRUE(e.focal_separable);
  EXPECT_NEAR(e.tilt_rad, 0.65, 0.05);
  EXPECT_NEAR(e.focal_m / truth.focal_m, 1.0, 1e-8);
  EXPECT_NEAR(e.kappa_per_m2 / truth.kappa_per_m2, 1.0, 1e-6);
  EXPECT_LT(rotationError_rad(e.pose.R, pose.R), 1e-9);
  EXPECT_LT((e.pose.T - pose.T).norm(), 1e-9 * pose.T.norm());
}

TEST(TsaiCalibration, RecoversANoiseFreeCameraFromAWrongCentreGuess) {
  std::mt19937_64 rng(2);
  const TsaiIntrinsics truth = truthIntrinsics();
  std::vector<TsaiView> views;
  for (const auto& pose : truthPoses()) views.push_back(render(CameraModel(truth, pose), 0.0, rng));
  const TsaiCalibration c = calibrateTsai(views, knownFrom(truth));
  const TsaiIntrinsics& k = c.intrinsics;
  if (verbose())
    std::printf("noise-free: f %.9g m (truth %.9g), q %.9g (truth %.9g), centre (%.9f, %.9f), rms %.3g px, %d it\n",
                k.focal_m, truth.focal_m, k.kappa_per_m2, truth.kappa_per_m2, k.centre_x_px, k.centre_y_px, c.rms_px,
                c.iterations);
  EXPECT_NEAR(k.focal_m / truth.focal_m, 1.0, 1e-6);
  EXPECT_NEAR(k.kappa_per_m2 / truth.kappa_per_m2, 1.0, 1e-6);
  EXPECT_NEAR(k.centre_x_px, truth.centre_x_px, 1e-6 * truth.centre_x_px);
  EXPECT_NEAR(k.centre_y_px, truth.centre_y_px, 1e-6 * truth.centre_y_px);
  EXPECT_LT(c.rms_px, 1e-6);
  ASSERT_EQ(c.poses.size(), views.size());
  for (size_t v = 0; v < views.size(); ++v) {
    EXPECT_LT(rotationError_rad(c.poses[v].R, truthPoses()[v].R), 1e-6) << v;
    EXPECT_LT((c.poses[v].T - truthPoses()[v].T).norm(), 1e-6 * truthPoses()[v].T.norm()) << v;
    EXPECT_LT(c.view_rms_px[v], 1e-6) << v;
  }
}

TEST(TsaiCalibration, WithTheCentreFixedAtTheTruthTheRestIsRecoveredAndTheCentreKept) {
  std::mt19937_64 rng(7);
  const TsaiIntrinsics truth = truthIntrinsics();
  std::vector<TsaiView> views;
  for (const auto& pose : truthPoses()) views.push_back(render(CameraModel(truth, pose), 0.0, rng));
  TsaiCalibrationOptions o = knownFrom(truth);
  o.known.centre_x_px = truth.centre_x_px, o.known.centre_y_px = truth.centre_y_px;
  o.refine_centre = false;
  const TsaiCalibration c = calibrateTsai(views, o);
  EXPECT_EQ(c.intrinsics.centre_x_px, truth.centre_x_px);
  EXPECT_EQ(c.intrinsics.centre_y_px, truth.centre_y_px);
  EXPECT_EQ(c.centre_x_std_px, 0.0);
  EXPECT_NEAR(c.intrinsics.focal_m / truth.focal_m, 1.0, 1e-6);
  EXPECT_NEAR(c.intrinsics.kappa_per_m2 / truth.kappa_per_m2, 1.0, 1e-6);
  EXPECT_LT(c.rms_px, 1e-6);
}

TEST(TsaiCalibration, WithTenthPixelNoiseTheErrorsAreWithinTolerance) {
  // σ = 0.1 px per coordinate. The expected RMS of the 2-D residual (OpenCV's definition,
  // per point) at the optimum is σ sqrt((2N − P)/N): N points, P = 4 + 6 views parameters.
  std::mt19937_64 rng(3);
  const double sigma_px = 0.1;
  const TsaiIntrinsics truth = truthIntrinsics();
  std::vector<TsaiView> views;
  for (const auto& pose : truthPoses()) views.push_back(render(CameraModel(truth, pose), sigma_px, rng));
  const TsaiCalibration c = calibrateTsai(views, knownFrom(truth));
  const TsaiIntrinsics& k = c.intrinsics;
  const double N = 54.0 * static_cast<double>(views.size()), P = 4 + 6.0 * static_cast<double>(views.size());
  const double expected_rms_px = sigma_px * std::sqrt((2 * N - P) / N);
  double worst_rot_rad = 0, worst_t_m = 0;
  for (size_t v = 0; v < views.size(); ++v) {
    worst_rot_rad = std::max(worst_rot_rad, rotationError_rad(c.poses[v].R, truthPoses()[v].R));
    worst_t_m = std::max(worst_t_m, (c.poses[v].T - truthPoses()[v].T).norm());
  }
  if (verbose())
    std::printf("σ = 0.1 px: f %.6g m (%+.3f %%), q %.5g (%+.2f %%), centre (%.3f, %.3f) (truth %.2f, %.2f), "
                "±(%.3g m, %.3g, %.3f, %.3f px), rms %.4f px (expected %.4f), worst pose error %.4f° %.3f mm, %d it\n",
                k.focal_m, 100 * (k.focal_m / truth.focal_m - 1), k.kappa_per_m2,
                100 * (k.kappa_per_m2 / truth.kappa_per_m2 - 1), k.centre_x_px, k.centre_y_px, truth.centre_x_px,
                truth.centre_y_px, c.focal_std_m, c.kappa_std_per_m2, c.centre_x_std_px, c.centre_y_std_px, c.rms_px,
                expected_rms_px, worst_rot_rad * 180 / kPi, worst_t_m * 1e3, c.iterations);
  // The errors against the truth within 4σ of the estimate's own covariance, and that covariance
  // small enough to matter (its 1σ here: f 0.11 %, q 5.5 %, centre 0.8 px; 100 other noise draws all passed).
  EXPECT_NEAR(k.focal_m, truth.focal_m, 4 * c.focal_std_m);
  EXPECT_NEAR(k.kappa_per_m2, truth.kappa_per_m2, 4 * c.kappa_std_per_m2);
  EXPECT_NEAR(k.centre_x_px, truth.centre_x_px, 4 * c.centre_x_std_px);
  EXPECT_NEAR(k.centre_y_px, truth.centre_y_px, 4 * c.centre_y_std_px);
  EXPECT_LT(c.focal_std_m, 0.003 * truth.focal_m);
  EXPECT_LT(c.kappa_std_per_m2, 0.15 * truth.kappa_per_m2);
  EXPECT_LT(std::max(c.centre_x_std_px, c.centre_y_std_px), 2.0);
  // The optimum fits the noisy pixels no worse than the truth does, and better only by about the
  // P fitted parameters' share: E|r|² = (2N − P) σ² at the optimum against 2N σ² at the truth.
  double truth_px2 = 0;
  for (size_t v = 0; v < views.size(); ++v)
    truth_px2 += std::pow(reprojectionRms(CameraModel(truth, truthPoses()[v]), views[v]), 2) * 54.0;
  const double truth_rms_px = std::sqrt(truth_px2 / N);
  EXPECT_LE(c.rms_px, truth_rms_px);
  EXPECT_GE(c.rms_px, 0.95 * truth_rms_px * std::sqrt((2 * N - P) / (2 * N)));
  EXPECT_NEAR(c.rms_px, expected_rms_px, 0.15 * expected_rms_px);
  EXPECT_LT(worst_rot_rad, 0.3 * kPi / 180);
  EXPECT_LT(worst_t_m, 0.004);
}

TEST(TsaiCalibration, AFrontoParallelViewTakesItsFocalLengthFromTheOthers) {
  std::mt19937_64 rng(4);
  const TsaiIntrinsics truth = truthIntrinsics();
  const CameraPose frontal = CameraPose::lookAt(kBoardCentre + Eigen::Vector3d(0, 0, 0.6), kBoardCentre, Eigen::Vector3d::UnitY());
  std::vector<TsaiView> views{render(CameraModel(truth, frontal), 0.0, rng)};
  for (const auto& pose : truthPoses()) views.push_back(render(CameraModel(truth, pose), 0.0, rng));
  const TsaiCalibrationOptions o = knownFrom(truth);
  EXPECT_FALSE(tsaiSingleView(views[0], o).focal_separable);
  const TsaiCalibration c = calibrateTsai(views, o);
  EXPECT_NEAR(c.intrinsics.focal_m / truth.focal_m, 1.0, 1e-6);
  EXPECT_LT((c.poses[0].T - frontal.T).norm(), 1e-6 * frontal.T.norm());
  EXPECT_LT(rotationError_rad(c.poses[0].R, frontal.R), 1e-6);
}

TEST(TsaiCalibration, RefusesABoardParallelToTheImagePlane) {
  const TsaiIntrinsics truth = truthIntrinsics();
  const CameraPose frontal = CameraPose::lookAt(kBoardCentre + Eigen::Vector3d(0, 0, 0.6), kBoardCentre, Eigen::Vector3d::UnitY());
  for (double noise_px : {0.0, 0.1}) {
    std::mt19937_64 rng(5);
    EXPECT_EQ(codeOf({render(CameraModel(truth, frontal), noise_px, rng)}, knownFrom(truth)), TsaiErrorCode::Degenerate)
        << noise_px;
  }
}

TEST(TsaiCalibration, RefusesTooFewCollinearOrOffPlanePoints) {
  std::mt19937_64 rng(6);
  const TsaiIntrinsics truth = truthIntrinsics();
  const CameraModel camera(truth, truthPoses()[0]);
  const TsaiCalibrationOptions o = knownFrom(truth);
  const std::vector<Eigen::Vector3d> all = board();
  EXPECT_EQ(codeOf({render(camera, 0.0, rng, {all.begin(), all.begin() + 4})}, o), TsaiErrorCode::TooFewPoints);
  EXPECT_EQ(codeOf({render(camera, 0.0, rng, {all.begin(), all.begin() + 9})}, o), TsaiErrorCode::Degenerate);  // one row
  TsaiView off_plane = render(camera, 0.0, rng);
  off_plane.target_m[3].z() = 0.01;
  EXPECT_EQ(codeOf({off_plane}, o), TsaiErrorCode::InvalidInput);
  TsaiView short_pixels = render(camera, 0.0, rng);
  short_pixels.pixels_px.pop_back();
  EXPECT_EQ(codeOf({short_pixels}, o), TsaiErrorCode::InvalidInput);
  EXPECT_EQ(codeOf({}, o), TsaiErrorCode::InvalidInput);
}

TEST(TsaiCalibration, OnOpenCvsChessboardViewsReprojectsAsWellAsCalibrateCamera) {
  // opencv-doc's left01..left14.jpg (there is no left10): 9×6 inner corners, square size
  // unknown, so 1 unit per square; the pixel pitch is unknown too: dx = dy = 1e-5 m nominal,
  // which scales f in metres (and q) but leaves the projection, hence the RMS, unchanged.
  const std::string dir = RHECS_OPENCV_SAMPLES;
  if (!std::filesystem::exists(dir + "/left01.jpg")) {
    if (const char* ci = std::getenv("CI"); ci && std::string(ci) == "true") FAIL() << "CI: opencv-doc not installed";
    GTEST_SKIP() << "opencv-doc is not installed";
  }
  const cv::Size pattern(9, 6);
  std::vector<std::vector<cv::Point3f>> object;
  std::vector<std::vector<cv::Point2f>> image;
  std::vector<TsaiView> views;
  cv::Size size;
  for (int n = 1; n <= 14; ++n) {
    const std::string path = dir + cv::format("/left%02d.jpg", n);
    if (!std::filesystem::exists(path)) continue;  // left10
    const cv::Mat gray = cv::imread(path, cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(gray.empty()) << path;
    size = gray.size();
    std::vector<cv::Point2f> corners;
    if (!cv::findChessboardCorners(gray, pattern, corners, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE))
      continue;
    cv::cornerSubPix(gray, corners, cv::Size(11, 11), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.001));
    TsaiView v;
    std::vector<cv::Point3f> obj;
    for (int i = 0; i < pattern.area(); ++i) {
      obj.emplace_back(static_cast<float>(i % pattern.width), static_cast<float>(i / pattern.width), 0.0f);
      v.target_m.emplace_back(i % pattern.width, i / pattern.width, 0.0);
      v.pixels_px.emplace_back(corners[i].x, corners[i].y);
    }
    object.push_back(obj), image.push_back(corners), views.push_back(v);
  }
  ASSERT_GE(views.size(), 10u) << "the chessboard was found in too few of the views";

  // OpenCV with a model comparable to Tsai's: one radial coefficient (k1), no tangential terms,
  // fx = fy (sx = 1 for a coplanar target), the centre free.
  cv::Mat K = cv::Mat::eye(3, 3, CV_64F), dist;
  std::vector<cv::Mat> rvecs, tvecs;
  const double opencv_rms_px = cv::calibrateCamera(object, image, size, K, dist, rvecs, tvecs,
                                                   cv::CALIB_FIX_K2 | cv::CALIB_FIX_K3 | cv::CALIB_ZERO_TANGENT_DIST |
                                                       cv::CALIB_FIX_ASPECT_RATIO);
  TsaiCalibrationOptions o;
  o.known.pitch_x_m = o.known.pitch_y_m = 1e-5;
  o.known.scale_x = 1.0;
  o.known.width_px = size.width, o.known.height_px = size.height;
  o.known.centre_x_px = 0.5 * (size.width - 1), o.known.centre_y_px = 0.5 * (size.height - 1);  // pixel centres at integers
  const TsaiCalibration c = calibrateTsai(views, o);
  const TsaiIntrinsics& k = c.intrinsics;
  if (verbose())
    std::printf("%zu views: Tsai rms %.4f px (f %.2f px, q %.5g /m², k = q rho_ref^2 %.4f, centre (%.2f, %.2f), %d it); "
                "OpenCV rms %.4f px (f %.2f px, k1 %.4f, centre (%.2f, %.2f))\n",
                views.size(), c.rms_px, k.focalY_px(), k.kappa_per_m2,
                k.kappa_per_m2 * (std::pow(0.5 * size.width * 1e-5, 2) + std::pow(0.5 * size.height * 1e-5, 2)),
                k.centre_x_px, k.centre_y_px, c.iterations, opencv_rms_px, K.at<double>(1, 1), dist.at<double>(0),
                K.at<double>(0, 2), K.at<double>(1, 2));
  if (verbose()) {
    for (size_t v = 0; v < views.size(); ++v) {
      const TsaiViewEstimate e = tsaiSingleView(views[v], o);
      std::printf("  view %zu: stage 2 %s, tilt %.1f°, f %.1f px; final rms %.4f px\n", v,
                  e.focal_separable ? "separable" : "singular", e.tilt_rad * 180 / kPi, e.focal_m / 1e-5,
                  c.view_rms_px[v]);
    }
  }
  EXPECT_LE(c.rms_px, 1.10 * opencv_rms_px);
  // Independent checks of the model's meaning: the same focal length and centre as OpenCV's to a
  // few per cent / pixels (the distortion models differ: Tsai's maps distorted to undistorted).
  EXPECT_NEAR(k.focalY_px() / K.at<double>(1, 1), 1.0, 0.03);
  EXPECT_NEAR(k.centre_x_px, K.at<double>(0, 2), 10.0);
  EXPECT_NEAR(k.centre_y_px, K.at<double>(1, 2), 10.0);
}
