// `rhecs calibrate` (issue 14) on real images: opencv-doc's chessboard pairs (left01..14.jpg,
// right01..14.jpg; 9×6 inner corners). Two independent truths: OpenCV's own stereo_calib sample
// procedure on the same images (our stereo RMS must not be worse), and the board's known square
// size (the written rig must triangulate the corners back to it).
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <regex>
#include <sstream>

#include "scratch.hpp"
#include "calibrate/calibrate.hpp"
#include "rhecs/domain/stereo_rig.hpp"
#include "rhecs/domain/triangulation.hpp"

extern char** environ;
namespace fs = std::filesystem;

namespace {

constexpr double kSquare_m = 0.025;
const cv::Size kBoard{9, 6};

fs::path scratch() { return rhecs::test::scratchDir("calibrate"); }
using rhecs::test::slurp;

using Result = rhecs::test::ToolResult;
Result runTool(const std::vector<std::string>& args) { return rhecs::test::runTool(scratch(), args); }

/// The sample pairs present on this machine (opencv-doc has no left10/right10): a .jpg, or a
/// .jpg.gz unpacked into the scratch folder.
std::vector<std::pair<std::string, std::string>> samplePairs() {
  std::vector<std::pair<std::string, std::string>> pairs;
  auto find = [](const std::string& name) -> std::string {
    const fs::path plain = fs::path(RHECS_OPENCV_SAMPLES) / name, packed = plain.string() + ".gz";
    if (fs::exists(plain)) return plain.string();
    if (!fs::exists(packed)) return "";
    const fs::path to = scratch() / name;
    const std::string unpack = "gzip -dc '" + packed.string() + "' > '" + to.string() + "'";
    return std::system(unpack.c_str()) == 0 ? to.string() : "";
  };
  for (int n = 1; n <= 14; ++n) {
    const std::string l = find(cv::format("left%02d.jpg", n)), r = find(cv::format("right%02d.jpg", n));
    if (!l.empty() && !r.empty()) pairs.emplace_back(l, r);
  }
  return pairs;
}

/// OpenCV's samples/cpp/stereo_calib.cpp, corner detection: findChessboardCorners, at scale 1
/// then 2, then cornerSubPix 11×11.
std::optional<std::vector<cv::Point2f>> sampleCorners(const std::string& path) {
  const cv::Mat img = cv::imread(path, cv::IMREAD_GRAYSCALE);
  for (int scale = 1; scale <= 2; ++scale) {
    cv::Mat timg = img;
    if (scale > 1) cv::resize(img, timg, {}, scale, scale, cv::INTER_LINEAR_EXACT);
    std::vector<cv::Point2f> corners;
    if (!cv::findChessboardCorners(timg, kBoard, corners, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) continue;
    for (cv::Point2f& c : corners) c *= 1.0f / static_cast<float>(scale);
    cv::cornerSubPix(img, corners, {11, 11}, {-1, -1}, {cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 30, 0.01});
    return corners;
  }
  return std::nullopt;
}

struct SamplePoints {
  std::vector<std::string> left_paths;
  std::vector<std::vector<cv::Point3f>> object;
  std::vector<std::vector<cv::Point2f>> image[2];
  cv::Size size;
};

SamplePoints sampleDetections(const std::vector<std::pair<std::string, std::string>>& pairs) {
  SamplePoints s;
  s.size = cv::imread(pairs.front().first).size();
  std::vector<cv::Point3f> board;
  for (int i = 0; i < kBoard.height; ++i)
    for (int j = 0; j < kBoard.width; ++j) board.emplace_back(static_cast<float>(j * kSquare_m), static_cast<float>(i * kSquare_m), 0.f);
  for (const auto& [l, r] : pairs) {
    auto cl = sampleCorners(l), cr = sampleCorners(r);
    if (!cl || !cr) continue;  // the sample keeps only the pairs found in both
    s.image[0].push_back(*cl), s.image[1].push_back(*cr), s.object.push_back(board), s.left_paths.push_back(l);
  }
  return s;
}

/// The same without the pairs whose left image is in `without`.
SamplePoints withoutPairs(const SamplePoints& s, const std::string& without) {
  SamplePoints out;
  out.size = s.size;
  for (std::size_t i = 0; i < s.object.size(); ++i) {
    if (without.find("rejected " + s.left_paths[i] + " / ") != std::string::npos) continue;
    out.left_paths.push_back(s.left_paths[i]), out.object.push_back(s.object[i]);
    for (int c = 0; c < 2; ++c) out.image[c].push_back(s.image[c][i]);
  }
  return out;
}

/// The sample's stereoCalibrate: initCameraMatrix2D, then its flags.
double sampleStereoRms(const SamplePoints& s) {
  cv::Mat K[2], D[2], R, T, E, F;
  for (int i = 0; i < 2; ++i) K[i] = cv::initCameraMatrix2D(s.object, s.image[i], s.size, 0);
  return cv::stereoCalibrate(s.object, s.image[0], s.image[1], K[0], D[0], K[1], D[1], s.size, R, T, E, F,
                             cv::CALIB_FIX_ASPECT_RATIO + cv::CALIB_ZERO_TANGENT_DIST + cv::CALIB_USE_INTRINSIC_GUESS +
                                 cv::CALIB_SAME_FOCAL_LENGTH + cv::CALIB_RATIONAL_MODEL + cv::CALIB_FIX_K3 + cv::CALIB_FIX_K4 +
                                 cv::CALIB_FIX_K5,
                             {cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-5});
}

double number(const std::string& text, const std::string& pattern) {
  std::smatch m;
  if (!std::regex_search(text, m, std::regex(pattern))) return std::nan("");
  return std::stod(m[1].str());
}

/// Triangulates a pair's corners through the rig (backProject, then the rays' midpoint) and
/// returns the mean distance between neighbouring corners, along rows and columns.
double meanNeighbourDistance_m(const rhecs::StereoRig& rig, const std::vector<cv::Point2f>& left, const std::vector<cv::Point2f>& right) {
  std::vector<Eigen::Vector3d> world;
  for (std::size_t i = 0; i < left.size(); ++i) {
    const rhecs::Triangulated t =
        rhecs::triangulateMidpoint(rig.camera[0].backProject({left[i].x, left[i].y}), rig.camera[1].backProject({right[i].x, right[i].y}));
    EXPECT_TRUE(t.ok()) << t.reason;
    world.push_back(t.ok() ? *t.point_m : Eigen::Vector3d::Zero());
  }
  const auto at = [&](int col, int row) { return world[static_cast<std::size_t>(row * kBoard.width + col)]; };
  double sum_m = 0;
  int n = 0;
  for (int row = 0; row < kBoard.height; ++row)
    for (int col = 0; col < kBoard.width; ++col) {
      if (col + 1 < kBoard.width) sum_m += (at(col + 1, row) - at(col, row)).norm(), ++n;
      if (row + 1 < kBoard.height) sum_m += (at(col, row + 1) - at(col, row)).norm(), ++n;
    }
  return sum_m / n;
}

bool verbose() { return std::getenv("RHECS_TEST_VERBOSE") != nullptr; }

class CalibrateSamples : public ::testing::Test {
 protected:
  void SetUp() override {
    pairs_ = samplePairs();
    if (pairs_.size() >= 3) return;
    // CI installs opencv-doc (.ci/deps): there a missing sample set is a failure, not a skip.
    if (const char* ci = std::getenv("CI"); ci && std::string(ci) == "true") FAIL() << "CI: opencv-doc's chessboard pairs not installed";
    GTEST_SKIP() << "opencv-doc's left/right chessboard images are not installed";
  }
  std::vector<std::string> stereoArgs(const std::string& output, std::size_t n) const {
    std::vector<std::string> a = {"calibrate", "stereo", "--size", "9x6", "--square", std::to_string(kSquare_m), "--output", output, "--left"};
    for (std::size_t i = 0; i < n; ++i) a.push_back(pairs_[i].first);
    a.push_back("--right");
    for (std::size_t i = 0; i < n; ++i) a.push_back(pairs_[i].second);
    return a;
  }
  std::vector<std::pair<std::string, std::string>> pairs_;
};

}  // namespace

TEST_F(CalibrateSamples, StereoRmsNoWorseThanOpenCvsSampleAndTheRigGivesTheSquaresBack) {
  const fs::path rig_file = scratch() / "rig.yaml";
  const Result r = runTool(stereoArgs(rig_file.string(), pairs_.size()));
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  if (verbose()) std::cout << r.out;
  const double ours = number(r.out, "stereo RMS ([0-9.]+) px");
  const SamplePoints sample = sampleDetections(pairs_);
  ASSERT_GE(sample.object.size(), 3u);
  // The tool leaves out the pairs whose views are outliers in their camera's own calibration: the
  // sample's procedure is given the same pairs (on all of them its RMS is only higher).
  const SamplePoints used = withoutPairs(sample, r.out);
  const double reference_all = sampleStereoRms(sample), reference = sampleStereoRms(used);
  std::cout << "stereo RMS: rhecs " << ours << " px; OpenCV's stereo_calib procedure " << reference << " px on the same "
            << used.object.size() << " pairs, " << reference_all << " px on all " << sample.object.size() << "\n";
  EXPECT_LE(ours, reference);
  EXPECT_LE(reference, reference_all);
  EXPECT_NEAR(number(r.out, "baseline ([0-9.]+) m"), 0.0, 1.0);  // a real rig's, read below against the squares
  EXPECT_TRUE(fs::exists(rig_file.string().substr(0, rig_file.string().size() - 5) + ".left.coverage.png"));
  const cv::Mat coverage = cv::imread((scratch() / "rig.right.coverage.png").string());
  EXPECT_EQ(coverage.size(), sample.size);
  const double covered = number(r.out, "coverage ([0-9.]+) %");
  EXPECT_GT(covered, 10.0);
  EXPECT_LE(covered, 100.0);

  // The written rig, read back, triangulates the corners (our detector's are not used: the
  // sample's) into squares of the board's size.
  const rhecs::StereoRig rig = rhecs::loadStereoRig(rig_file.string());
  ASSERT_GE(used.object.size(), 10u);  // no more than the odd bad pair left out
  for (std::size_t v = 0; v < sample.object.size(); ++v) {
    const double mean_m = meanNeighbourDistance_m(rig, sample.image[0][v], sample.image[1][v]);
    // A pair the tool rejected (its corners fit no camera as well as the others') is measured too,
    // with twice the tolerance: it shows what such a view does, not how well the rig is known.
    const bool used_pair = r.out.find("rejected " + sample.left_paths[v] + " / ") == std::string::npos;
    std::cout << sample.left_paths[v] << (used_pair ? "" : " (rejected by the tool)") << ": mean neighbouring-corner distance "
              << mean_m * 1000 << " mm\n";
    EXPECT_NEAR(mean_m, kSquare_m, (used_pair ? 0.01 : 0.02) * kSquare_m) << sample.left_paths[v];
  }
}

TEST_F(CalibrateSamples, CameraWritesItsFileAndCoverage) {
  const fs::path out = scratch() / "left_camera.yaml";
  std::vector<std::string> a = {"calibrate", "camera", "--size", "9x6", "--square", "0.025", "--output", out.string()};
  for (const auto& p : pairs_) a.push_back(p.first);
  const Result r = runTool(a);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  if (verbose()) std::cout << r.out;
  const double rms = number(r.out, "\n  RMS ([0-9.]+) px");
  EXPECT_GT(rms, 0.05);
  EXPECT_LT(rms, 0.5);
  const std::string file = slurp(out);
  EXPECT_NE(file.find("camera:"), std::string::npos);
  EXPECT_NE(file.find("lens: opencv"), std::string::npos);
  EXPECT_NE(file.find("camera_matrix:"), std::string::npos);
  EXPECT_TRUE(fs::exists(scratch() / "left_camera.coverage.png"));
}

TEST_F(CalibrateSamples, TooFewPairsFailWithTheReasonLast) {
  const Result r = runTool(stereoArgs((scratch() / "few.yaml").string(), 2));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("only 2 usable"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(scratch() / "few.yaml"));
}

TEST_F(CalibrateSamples, AViewWithoutThePatternIsRejectedAndNamed) {
  const fs::path blank = scratch() / "blank.png";
  cv::imwrite(blank.string(), cv::Mat(480, 640, CV_8U, cv::Scalar(128)));
  std::vector<std::string> a = {"calibrate", "camera", "--size", "9x6", "--square", "0.025", blank.string()};
  for (std::size_t i = 0; i < 3; ++i) a.push_back(pairs_[i].first);
  const Result r = runTool(a);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("rejected " + blank.string() + ": pattern not found"), std::string::npos) << r.out;
}

TEST(Calibrate, AMissingImageIsNamed) {
  const Result r = runTool({"calibrate", "camera", "--size", "9x6", "--square", "0.025", "/nonexistent/view01.png"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("/nonexistent/view01.png"), std::string::npos) << r.err;
}

TEST(Calibrate, HelpListsTheCommands) {
  const Result top = runTool({"--help"});
  EXPECT_NE(top.out.find("calibrate"), std::string::npos);
  const Result sub = runTool({"calibrate", "--help"});
  EXPECT_EQ(sub.exit_code, 0);
  EXPECT_NE(sub.out.find("camera"), std::string::npos);
  EXPECT_NE(sub.out.find("stereo"), std::string::npos);
  EXPECT_EQ(runTool({"calibrate"}).exit_code, 2);
  EXPECT_EQ(runTool({"calibrate", "stereo", "--size", "9x6", "--square", "0.025", "--left", "a.png"}).exit_code, 2);
}

// OpenCV's x_right = R x_left + T against rhecs's pose: a point in the left camera's frame (the
// world) must land where OpenCV puts it in the right camera's.
TEST(Calibrate, OpenCvsRelativePoseBecomesTheRightCamerasPose) {
  rhecs::calib::StereoCalibration s;
  for (auto& c : s.camera) {
    c.size_px = {640, 480};
    c.camera_matrix = (cv::Mat_<double>(3, 3) << 800, 0, 320, 0, 790, 240, 0, 0, 1);
    c.distortion = cv::Mat::zeros(1, 5, CV_64F);
  }
  cv::Mat rvec = (cv::Mat_<double>(3, 1) << 0.02, -0.1, 0.03);
  cv::Rodrigues(rvec, s.R);
  s.T = (cv::Mat_<double>(3, 1) << -0.1, 0.002, 0.004);
  const rhecs::StereoRig rig = rhecs::calib::toRig(s, 6e-6);
  const Eigen::Vector3d x(0.05, -0.02, 0.8);
  cv::Mat cx = s.R * (cv::Mat_<double>(3, 1) << x.x(), x.y(), x.z()) + s.T;
  const Eigen::Vector3d expected(cx.at<double>(0), cx.at<double>(1), cx.at<double>(2));
  EXPECT_LT((rig.camera[1].toCamera(x) - expected).norm(), 1e-12);
  EXPECT_LT((rig.camera[0].toCamera(x) - x).norm(), 1e-15);
  EXPECT_NEAR(rig.camera[0].intrinsics().focalX_px(), 800, 1e-9);
  EXPECT_NEAR(rig.camera[0].intrinsics().focalY_px(), 790, 1e-9);
  // And the pixels agree with cv::projectPoints through the rig file's round trip.
  const rhecs::StereoRig back = rhecs::stereoRigFromYaml(rhecs::stereoRigToYaml(rig), "rig");
  std::vector<cv::Point2f> px;
  cv::projectPoints(std::vector<cv::Point3f>{{0.05f, -0.02f, 0.8f}}, rvec, s.T, s.camera[1].camera_matrix, s.camera[1].distortion, px);
  const auto ours = back.camera[1].projectPoint(x);
  ASSERT_TRUE(ours.has_value());
  EXPECT_NEAR(ours->x(), px[0].x, 1e-3);
  EXPECT_NEAR(ours->y(), px[0].y, 1e-3);
}

// The circle grids: drawn as OpenCV lays them out (Board::objectPoints, 1 unit = 40 px), found
// by detectPattern, the centres where they were drawn and in objectPoints' order.
TEST(Calibrate, CircleGridsAreFoundInObjectPointsOrder) {
  for (const auto pattern : {rhecs::calib::Pattern::Circles, rhecs::calib::Pattern::AsymmetricCircles}) {
    const rhecs::calib::Board board{pattern, {pattern == rhecs::calib::Pattern::Circles ? 7 : 4, 5}, 1.0};
    cv::Mat image(480, 640, CV_8U, cv::Scalar(255));
    const cv::Point2f origin(120, 100);
    for (const cv::Point3f& p : board.objectPoints()) cv::circle(image, origin + cv::Point2f(p.x, p.y) * 40, 10, cv::Scalar(0), cv::FILLED, cv::LINE_AA);
    const rhecs::calib::Detection d = rhecs::calib::detectPattern(image, board);
    ASSERT_TRUE(d.found) << static_cast<int>(pattern);
    const std::vector<cv::Point3f> object = board.objectPoints();
    ASSERT_EQ(d.points_px.size(), object.size());
    double worst_px = 0;
    for (std::size_t i = 0; i < object.size(); ++i)
      worst_px = std::max(worst_px, static_cast<double>(cv::norm(d.points_px[i] - (origin + cv::Point2f(object[i].x, object[i].y) * 40))));
    // In order, or in the reverse order (the grid turned 180°): both are views of one board.
    double worst_reversed_px = 0;
    for (std::size_t i = 0; i < object.size(); ++i)
      worst_reversed_px = std::max(worst_reversed_px, static_cast<double>(cv::norm(d.points_px[object.size() - 1 - i] -
                                                                                   (origin + cv::Point2f(object[i].x, object[i].y) * 40))));
    EXPECT_LT(std::min(worst_px, worst_reversed_px), 0.5) << static_cast<int>(pattern);
  }
}

TEST(Calibrate, BadSizesAndPatternsAreRefused) {
  EXPECT_THROW(rhecs::calib::parseSize("9"), rhecs::calib::CalibrationError);
  EXPECT_THROW(rhecs::calib::parseSize("9x1"), rhecs::calib::CalibrationError);
  EXPECT_THROW(rhecs::calib::parseSize("9x6x"), rhecs::calib::CalibrationError);
  EXPECT_EQ(rhecs::calib::parseSize("9x6"), cv::Size(9, 6));
  EXPECT_THROW(rhecs::calib::parsePattern("charuco"), rhecs::calib::CalibrationError);
  EXPECT_EQ(rhecs::calib::coveragePath("/a/b/rig.yaml", "left"), "/a/b/rig.left.coverage.png");
  EXPECT_EQ(rhecs::calib::coveragePath("cam", ""), "cam.coverage.png");
}

TEST(Calibrate, AFileThatIsNoImageIsNamed) {
  const fs::path junk = scratch() / "junk.png";
  std::ofstream(junk) << "not a png";
  const Result r = runTool({"calibrate", "camera", "--size", "9x6", "--square", "0.025", junk.string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("'" + junk.string() + "': not an image"), std::string::npos) << r.err;
}

TEST(Calibrate, ConvertGoesThroughRossAndOpenCvsFilesAndBackToTheSamePixels) {
  // The simulated rig's file → ROS's pair → OpenCV's pair → a rig file: every point in the left
  // camera's frame images where the original rig images it (its world moved to the left camera),
  // within the series' deviation from Tsai's lens the tool reports (3e-4 px).
  const fs::path d = scratch() / "convert";
  fs::remove_all(d);
  const std::string original = std::string(RHECS_SOURCE_DIR) + "/pipelines/calibration/default_rig.yaml";
  const Result ros = runTool({"calibrate", "convert", original, (d / "ros").string(), "--to", "ros"});
  ASSERT_EQ(ros.exit_code, 0) << ros.err;
  EXPECT_NE(ros.out.find("note: camera 1: Tsai's q written as OpenCV's series"), std::string::npos) << ros.out;
  const Result cv = runTool({"calibrate", "convert", (d / "ros").string(), (d / "cv").string(), "--to", "opencv"});
  ASSERT_EQ(cv.exit_code, 0) << cv.err;
  const Result back = runTool({"calibrate", "convert", (d / "cv").string(), (d / "back.yaml").string(), "--pitch-um", "7.5"});
  ASSERT_EQ(back.exit_code, 0) << back.err;
  const rhecs::StereoRig a = rhecs::loadStereoRig(original), b = rhecs::loadStereoRig((d / "back.yaml").string());
  EXPECT_EQ(b.camera[0].intrinsics().lens, rhecs::LensModel::OpenCv);
  double worst_px = 0;
  for (double x : {-0.05, 0.0, 0.05})
    for (double y : {-0.05, 0.0, 0.05})
      for (double z : {-0.02, 0.04}) {
        const Eigen::Vector3d world = rhecs::DefaultRig::workspaceCentre() + Eigen::Vector3d(x, y, z);
        const auto pa = a.observe(world), pb = b.observe(a.camera[0].toCamera(world));
        ASSERT_TRUE(pa && pb);
        worst_px = std::max(worst_px, (*pa - *pb).cwiseAbs().maxCoeff());
      }
  EXPECT_LT(worst_px, 4e-4);
  EXPECT_NEAR(b.camera[0].intrinsics().focal_m, a.camera[0].intrinsics().focal_m, 1e-12);  // the same pitch given back
  const Result bad = runTool({"calibrate", "convert", (d / "nothing").string(), (d / "x.yaml").string()});
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("nothing: cannot load the calibration file"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(d / "x.yaml"));
  fs::remove_all(d);
}
