// `rhecs calibrate` on views the simulator renders (issue 14): pipelines/sim_calibration_views.yaml
// shows a 9×6 chessboard (28 mm squares) to both true cameras in 20 poses and records them; the
// tool calibrates the pair and Tsai's method (calibrateTsai) the left views. The truth is the
// simulator's own rig, DefaultRig::rig() (f = 8 mm / 7.5 µm = 1066.67 px, centre (320, 240),
// Tsai q = 1200 /m²), which the calibration code never sees.
//
// The tolerances come from the views. Noise σ = 2 grey levels on a 180-level edge step, 6×6
// anti-aliasing: the corners (findChessboardCorners + cornerSubPix 11×11) fit at 0.047 px RMS,
// and as well (0.046 px) without noise: the error is the detector's (cornerSubPix on corners that
// perspective and the lens skew; the renderer test below measures it: ≤ 0.09 px, unbiased), not
// the pixels'. Over 20 views × 54 corners that puts the focal 0.6 px (0.06 %) and the centre
// up to 0.6 px off the truth, where Tsai's LM estimates a 1σ of 0.4 px (f) and 0.3 px (centre):
// the bounds below are 5–10× the errors measured, so that a changed seed or pose list does not
// trip them, while an error of the model (a pixel-centre convention off by half a pixel, the lens
// applied the wrong way, a wrong square size) does.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <regex>

#include "board.hpp"
#include "calibrate/calibrate.hpp"
#include "pipeline_helpers.hpp"
#include "rhecs/domain/stereo_rig.hpp"
#include "rhecs/domain/tsai_calibration.hpp"
#include "scene.hpp"
#include "scratch.hpp"

namespace fs = std::filesystem;
using namespace rhecs;

namespace {

constexpr double kSquare_m = 0.028;  // the pipeline's spacing_m

fs::path scratch() { return test::scratchDir("calibrate_sim"); }

double number(const std::string& text, const std::string& pattern) {
  std::smatch m;
  if (!std::regex_search(text, m, std::regex(pattern))) return std::nan("");
  return std::stod(m[1].str());
}

std::vector<std::string> pngs(const fs::path& dir) {
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".png") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  return files;
}

/// The recording, and the stereo calibration of it by the tool, made once for the whole suite.
class SimCalibration : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    fs::remove_all(dir());
    const RunResult r = test::runPipelineFile("sim_calibration_views.yaml", {"stages.record.params.directory=" + (dir() / "rec").string()});
    ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
    left_ = pngs(dir() / "rec/left"), right_ = pngs(dir() / "rec/right");
    ASSERT_EQ(left_.size(), 20u);
    ASSERT_EQ(right_.size(), 20u);
  }
  static fs::path dir() { return scratch() / "views"; }
  static test::ToolResult calibrateStereo(double square_m, const std::string& output) { return runStereo(left_, right_, "chessboard", square_m, output); }
  static test::ToolResult runStereo(const std::vector<std::string>& left, const std::vector<std::string>& right,
                                    const std::string& pattern, double square_m, const std::string& output) {
    std::vector<std::string> a = {"calibrate", "stereo", "--pattern", pattern, "--size", "9x6", "--square", std::to_string(square_m),
                                  "--output", output, "--left"};
    a.insert(a.end(), left.begin(), left.end());
    a.push_back("--right");
    a.insert(a.end(), right.begin(), right.end());
    return test::runTool(scratch(), a);
  }
  static std::vector<std::string> left_, right_;
};
std::vector<std::string> SimCalibration::left_, SimCalibration::right_;

/// The right camera's pose in the left camera's frame: x_c2 = A x_c1 + b.
struct RelativePose {
  Eigen::Matrix3d A;
  Eigen::Vector3d b_m;
};
RelativePose relativePose(const StereoRig& rig) {
  const CameraPose &p1 = rig.camera[0].pose(), &p2 = rig.camera[1].pose();
  // x_c1 = R1ᵀ x_w + T1 → x_w = R1 (x_c1 − T1); x_c2 = R2ᵀ x_w + T2.
  const Eigen::Matrix3d A = p2.R.transpose() * p1.R;
  return {A, p2.T - A * p1.T};
}

double rotationAngle_rad(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a * b.transpose()).angle();
}

/// The lens's displacement at a distorted pixel: the pixel minus where the pinhole of the same
/// camera (focal, centre) images its ray.
Eigen::Vector2d lensDisplacement_px(const CameraModel& c, const Eigen::Vector2d& pixel) {
  const auto undistorted_m = c.undistortPixel(pixel);
  EXPECT_TRUE(undistorted_m.has_value()) << pixel.transpose();
  return pixel - c.sensorToPixel(undistorted_m.value_or(Eigen::Vector2d::Zero()));
}

/// The largest difference of two cameras' lens displacements over a 10-px grid of the image;
/// with `hulls`, only at the grid points inside one of them (where some view constrains the lens).
double worstLensDifference_px(const CameraModel& a, const CameraModel& b, const std::vector<std::vector<cv::Point2f>>& hulls = {}) {
  double worst_px = 0;
  const TsaiIntrinsics& k = a.intrinsics();
  for (int x = 0; x < k.width_px; x += 10)
    for (int y = 0; y < k.height_px; y += 10) {
      const cv::Point2f p(static_cast<float>(x), static_cast<float>(y));
      const bool constrained = hulls.empty() || std::any_of(hulls.begin(), hulls.end(), [&](const std::vector<cv::Point2f>& h) {
                                 return cv::pointPolygonTest(h, p, false) >= 0;
                               });
      if (!constrained) continue;
      const Eigen::Vector2d pixel(x, y);
      worst_px = std::max(worst_px, (lensDisplacement_px(a, pixel) - lensDisplacement_px(b, pixel)).norm());
    }
  return worst_px;
}

/// Each view's convex hull of its detected points.
std::vector<std::vector<cv::Point2f>> viewHulls(const std::vector<std::string>& files) {
  const calib::Board board{calib::Pattern::Chessboard, {9, 6}, kSquare_m};
  std::vector<std::vector<cv::Point2f>> hulls;
  for (const calib::Detection& d : calib::detectPatterns(files, board).views) {
    if (!d.found) continue;
    hulls.emplace_back();
    cv::convexHull(d.points_px, hulls.back());
  }
  return hulls;
}

}  // namespace

TEST_F(SimCalibration, StereoCalibrationFindsTheSimulatorsTrueRig) {
  const std::string rig_file = (scratch() / "sim_rig.yaml").string();
  const test::ToolResult r = calibrateStereo(kSquare_m, rig_file);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  if (std::getenv("RHECS_TEST_VERBOSE")) std::cout << r.out;
  EXPECT_EQ(r.out.find("rejected"), std::string::npos) << "every rendered view is usable";
  const StereoRig truth = DefaultRig::rig(), cal = loadStereoRig(rig_file);
  for (int i = 0; i < 2; ++i) {
    const TsaiIntrinsics &t = truth.camera[i].intrinsics(), &c = cal.camera[i].intrinsics();
    const double lens_px = worstLensDifference_px(truth.camera[i], cal.camera[i], viewHulls(i == 0 ? left_ : right_));
    std::printf("camera %d: fx %.3f fy %.3f px (true %.3f), centre (%.3f, %.3f) px (true (%.1f, %.1f)), lens %.4f px off where "
                "the views reach, %.4f px over the whole image\n", i + 1, c.focalX_px(), c.focalY_px(), t.focalY_px(), c.centre_x_px,
                c.centre_y_px, t.centre_x_px, t.centre_y_px, lens_px, worstLensDifference_px(truth.camera[i], cal.camera[i]));
    // 0.5 %: 5.3 px of 1067; measured 0.06 % (0.6 px), 1σ 0.04 % (Tsai's LM on the same corners).
    EXPECT_NEAR(c.focalX_px() / t.focalX_px(), 1.0, 0.005) << "camera " << i + 1;
    EXPECT_NEAR(c.focalY_px() / t.focalY_px(), 1.0, 0.005) << "camera " << i + 1;
    // 2 px: the centre is the worst-determined intrinsic (it trades with the views' rotations);
    // measured ≤ 0.62 px, 1σ ~0.3 px.
    EXPECT_NEAR(c.centre_x_px, t.centre_x_px, 2.0) << "camera " << i + 1;
    EXPECT_NEAR(c.centre_y_px, t.centre_y_px, 2.0) << "camera " << i + 1;
    // The lens by what it does to pixels (OpenCV's k1 k2 p1 p2 k3 against Tsai's q cannot be
    // compared coefficient by coefficient): the true displacement reaches ~2.3 px at the views'
    // outermost corners (4.3 px at the image's); 0.2 px where some view's corners reach. Beyond
    // them (the image's corners: the whole board must stay in both images) k3 is extrapolated.
    EXPECT_LT(lens_px, 0.2) << "camera " << i + 1;
  }
  // The tool's world is the left camera's, the simulator's the room's: compare relative poses.
  const RelativePose t = relativePose(truth), c = relativePose(cal);
  const double position_error_m = (c.b_m - t.b_m).norm(), rotation_error_rad = rotationAngle_rad(c.A, t.A);
  std::printf("right camera from the left: %.3f mm, %.3f mrad from the truth (baseline %.4f m)\n", position_error_m * 1e3,
              rotation_error_rad * 1e3, t.b_m.norm());
  // 1 mm of the 0.300 m baseline (0.3 %) and 2 mrad: the pose rests on 20 pairs of 54 corners
  // at ~0.95 m, where 0.05 px of corner error is 0.05 mm on the board; measured 0.18 mm, 0.65 mrad
  // (the rotation follows the two centres' errors: 0.6 px / 1067 px = 0.6 mrad).
  EXPECT_LT(position_error_m, 1e-3);
  EXPECT_LT(rotation_error_rad, 2e-3);
  EXPECT_NEAR(number(r.out, "baseline ([0-9.]+) m"), t.b_m.norm(), 1e-3);

  // A wrong square size (30 mm for 28) scales the whole geometry: the same views, calibrated so,
  // must fail the position bound above (by 7 % of 0.3 m).
  const std::string wrong_file = (scratch() / "wrong_square.yaml").string();
  ASSERT_EQ(calibrateStereo(0.030, wrong_file).exit_code, 0);
  const RelativePose w = relativePose(loadStereoRig(wrong_file));
  EXPECT_GT((w.b_m - t.b_m).norm(), 10 * 1e-3);
}

TEST_F(SimCalibration, TsaisMethodOnTheSameLeftViewsFindsTheTrueCamera) {
  const calib::Board board{calib::Pattern::Chessboard, {9, 6}, kSquare_m};
  const calib::CameraCalibration cv = calib::calibrateCamera(calib::detectPatterns(left_, board), board);
  ASSERT_EQ(cv.views.size(), left_.size());
  // The same views and corners to Tsai's method.
  std::vector<TsaiView> views;
  for (const auto& points : cv.points_px) {
    TsaiView v;
    for (const cv::Point3f& p : board.objectPoints()) v.target_m.emplace_back(p.x, p.y, p.z);
    for (const cv::Point2f& p : points) v.pixels_px.emplace_back(p.x, p.y);
    views.push_back(std::move(v));
  }
  const TsaiIntrinsics truth = DefaultRig::intrinsics();
  TsaiCalibrationOptions o;
  o.known.pitch_x_m = truth.pitch_x_m, o.known.pitch_y_m = truth.pitch_y_m, o.known.scale_x = 1.0;
  o.known.width_px = truth.width_px, o.known.height_px = truth.height_px;
  o.known.centre_x_px = 0.5 * (truth.width_px - 1), o.known.centre_y_px = 0.5 * (truth.height_px - 1);  // the guess
  const TsaiCalibration tsai = calibrateTsai(views, o);
  const TsaiIntrinsics& k = tsai.intrinsics;
  std::printf("Tsai: f %.4f ± %.4f mm (true %.4f), q %.1f ± %.1f /m² (true %.1f), centre (%.3f ± %.3f, %.3f ± %.3f) px, RMS %.4f px; "
              "OpenCV's RMS %.4f px\n", k.focal_m * 1e3, tsai.focal_std_m * 1e3, truth.focal_m * 1e3, k.kappa_per_m2, tsai.kappa_std_per_m2,
              truth.kappa_per_m2, k.centre_x_px, tsai.centre_x_std_px, k.centre_y_px, tsai.centre_y_std_px, tsai.rms_px, cv.rms_px);
  EXPECT_NEAR(k.focal_m / truth.focal_m, 1.0, 0.005);  // as OpenCV's focal above
  // 10 %: q moves a pixel by 4.3 px at most, ~1 px where most corners are; measured +1.9 %,
  // 1σ 1.0 % from the outer LM.
  EXPECT_NEAR(k.kappa_per_m2 / truth.kappa_per_m2, 1.0, 0.10);
  // From a guess 0.5 px off; as OpenCV's bound, with room for Tsai's fixed fx = fy (measured ≤ 0.37 px).
  EXPECT_NEAR(k.centre_x_px, truth.centre_x_px, 2.5);
  EXPECT_NEAR(k.centre_y_px, truth.centre_y_px, 2.5);
  // The views are rendered through Tsai's model: its one radial term fits them as well as
  // OpenCV's five (within 10 %; measured equal, 0.047 px), both at the corners' error.
  EXPECT_LT(tsai.rms_px, 1.10 * cv.rms_px);
  EXPECT_LT(cv.rms_px, 0.1);
}

// The circle grid, 9×6 at 28 mm, on the same poses: the centroids of whole discs are less
// skewed than saddle corners (RMS 0.009 px against 0.047), and the rig comes out closer.
TEST_F(SimCalibration, CircleGridViewsCalibrateCloserStill) {
  const fs::path rec = scratch() / "circles";
  fs::remove_all(rec);
  const RunResult run = test::runPipelineFile("sim_calibration_views.yaml", {"stages.record.params.directory=" + rec.string(),
                                                                              "stages.cameras.params.pattern=circles"});
  ASSERT_EQ(run.status, RunStatus::Completed) << run.error;
  const std::string rig_file = (scratch() / "circles_rig.yaml").string();
  const test::ToolResult r = runStereo(pngs(rec / "left"), pngs(rec / "right"), "circles", kSquare_m, rig_file);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_EQ(r.out.find("rejected"), std::string::npos) << "every rendered view is usable";
  const StereoRig truth = DefaultRig::rig(), cal = loadStereoRig(rig_file);
  for (int i = 0; i < 2; ++i) {
    const TsaiIntrinsics &t = truth.camera[i].intrinsics(), &c = cal.camera[i].intrinsics();
    std::printf("circles, camera %d: fx %.3f fy %.3f px, centre (%.3f, %.3f) px\n", i + 1, c.focalX_px(), c.focalY_px(), c.centre_x_px,
                c.centre_y_px);
    // Measured 0.005 % and 0.13 px: bounds 0.1 % and 1 px, still ~10× (the chessboard's are 5×
    // these because its corners are 5× worse).
    EXPECT_NEAR(c.focalX_px() / t.focalX_px(), 1.0, 0.001) << "camera " << i + 1;
    EXPECT_NEAR(c.focalY_px() / t.focalY_px(), 1.0, 0.001) << "camera " << i + 1;
    EXPECT_NEAR(c.centre_x_px, t.centre_x_px, 1.0) << "camera " << i + 1;
    EXPECT_NEAR(c.centre_y_px, t.centre_y_px, 1.0) << "camera " << i + 1;
  }
  const RelativePose t = relativePose(truth), c = relativePose(cal);
  std::printf("circles, right camera from the left: %.3f mm, %.3f mrad from the truth; stereo RMS %.4f px\n", (c.b_m - t.b_m).norm() * 1e3,
              rotationAngle_rad(c.A, t.A) * 1e3, number(r.out, "stereo RMS ([0-9.]+) px"));
  EXPECT_LT((c.b_m - t.b_m).norm(), 0.5e-3);  // as the chessboard's bounds, halved
  EXPECT_LT(rotationAngle_rad(c.A, t.A), 1e-3);
}

// The renderer alone, without noise: the detectors find the board's points where the true camera
// projects them, chessboard and circle grid, so the calibrations above measure the cameras, not
// a bias of the drawing.
TEST(SimBoard, RenderedPointsAreWhereTheTrueCameraProjectsThem) {
  const StereoRig rig = DefaultRig::rig();
  for (const sim::BoardPattern pattern : {sim::BoardPattern::Chessboard, sim::BoardPattern::Circles}) {
    sim::BoardLayout layout;
    layout.pattern = pattern;
    if (pattern == sim::BoardPattern::Circles) layout.cols = 7, layout.rows = 5, layout.spacing_m = 0.035, layout.circle_radius_m = 0.01;
    const calib::Board board{pattern == sim::BoardPattern::Chessboard ? calib::Pattern::Chessboard : calib::Pattern::Circles,
                             {layout.cols, layout.rows}, layout.spacing_m};
    sim::BoardPoseSequence sequence;
    sequence.views = 4;
    const auto poses = sim::boardPoses(sequence, layout, rig);
    for (std::size_t v = 0; v < poses.size(); ++v) {
      Image image(640, 480, 1, 128);
      sim::drawBoard(rig.camera[0], layout, poses[v], 8, image);
      const calib::Detection d = calib::detectPattern(cv::Mat(480, 640, CV_8U, image.pixels.data()), board);
      ASSERT_TRUE(d.found) << "view " << v;
      const auto points = layout.points_m();
      // A W×H grid is found in one of two orders (the board turned 180°): the nearer is taken.
      const auto distance_px = [&](const Eigen::Vector3d& board_point) {
        return (Eigen::Vector2d(d.points_px[0].x, d.points_px[0].y) - rig.camera[0].projectPoint(poses[v] * board_point).value()).norm();
      };
      const bool reversed = distance_px(points.back()) < distance_px(points.front());
      double worst_px = 0;
      Eigen::Vector2d mean_px = Eigen::Vector2d::Zero();
      for (std::size_t n = 0; n < points.size(); ++n) {
        const Eigen::Vector2d truth_px = rig.camera[0].projectPoint(poses[v] * points[reversed ? points.size() - 1 - n : n]).value();
        const Eigen::Vector2d error_px = Eigen::Vector2d(d.points_px[n].x, d.points_px[n].y) - truth_px;
        worst_px = std::max(worst_px, error_px.norm());
        mean_px += error_px / static_cast<double>(points.size());
      }
      if (pattern == sim::BoardPattern::Chessboard) {
        // cornerSubPix on an 8×8 anti-aliased, noise-free board: measured 0.07–0.09 px at worst
        // (the saddle's edges bent by perspective and lens), and no bias: the mean within 0.01 px
        // (a pixel-centre convention off by half a pixel would put it at 0.5 px).
        EXPECT_LT(worst_px, 0.12) << "view " << v;
        EXPECT_LT(mean_px.norm(), 0.01) << "view " << v;
      } else {
        // The blob's centroid, which perspective moves off the image of the centre (~0.05 px here).
        EXPECT_LT(worst_px, 0.15) << "view " << v;
      }
    }
  }
}
