// Calibration files of other tools (OpenCV's stereo_calib pair, ROS camera_info) against round
// trips and the rig's own projections: written and read back, every point in the left camera's
// frame images to the same pixels; the world frame moved to the left camera keeps every pixel.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/core/persistence.hpp>
#include <random>

#include "calibration_formats.hpp"
#include "rhecs/domain/stereo_rig.hpp"

using namespace rhecs;
namespace fs = std::filesystem;

namespace {
std::mt19937_64 rng(7);
double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); }

/// The simulated rig with OpenCV lenses of a real webcam's order, its world the robot's.
StereoRig openCvRig() {
  StereoRig rig = DefaultRig::rig();
  const OpenCvDistortion d[2] = {{-0.28, 0.07, 0.0012, -0.0008, 0.01}, {-0.25, 0.05, -0.0004, 0.0009, 0.0}};
  for (int i = 0; i < 2; ++i) {
    TsaiIntrinsics k = rig.camera[i].intrinsics();
    k.lens = LensModel::OpenCv, k.kappa_per_m2 = 0, k.opencv = d[i];
    k.scale_x = 1.003 + 0.002 * i, k.centre_x_px += 3.5 * (i + 1), k.centre_y_px -= 2.25;
    rig.camera[i] = CameraModel(k, rig.camera[i].pose());
  }
  return rig;
}

fs::path freshDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("rhecs_calib_formats_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

/// The largest pixel difference between two rigs over points in the workspace, given in the
/// world frame of `a` and mapped into `b`'s by `to_b`.
template <class Map>
double largestPixelDifference(const StereoRig& a, const StereoRig& b, Map to_b) {
  double worst = 0;
  for (int n = 0; n < 300; ++n) {
    const Eigen::Vector3d p = DefaultRig::workspaceCentre() + Eigen::Vector3d(uniform(-0.1, 0.1), uniform(-0.1, 0.1), uniform(-0.05, 0.1));
    const auto pa = a.observe(p), pb = b.observe(to_b(p));
    EXPECT_TRUE(pa && pb);
    if (pa && pb) worst = std::max(worst, (*pa - *pb).cwiseAbs().maxCoeff());
  }
  return worst;
}

/// A world point's coordinates in the rig's left camera frame.
auto inLeftCamera(const StereoRig& rig) {
  return [&rig](const Eigen::Vector3d& p) { return rig.camera[0].toCamera(p); };
}

void expectError(const std::function<void()>& f, const std::string& fragment) {
  try {
    f();
    ADD_FAILURE() << "no error; expected: " << fragment;
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}
}  // namespace

TEST(CalibrationFormats, TheWorldMovedToTheLeftCameraKeepsEveryPixel) {
  const StereoRig rig = openCvRig();
  const StereoRig rel = geometry::relativeToLeft(rig);
  EXPECT_LT((rel.camera[0].pose().R - Eigen::Matrix3d::Identity()).norm(), 1e-15);
  EXPECT_LT(rel.camera[0].pose().T.norm(), 1e-15);
  EXPECT_LT(largestPixelDifference(rig, rel, inLeftCamera(rig)), 1e-9);
}

TEST(CalibrationFormats, OpenCvsAndRossFilesRoundTripToTheSamePixels) {
  const StereoRig rig = openCvRig();
  geometry::ForeignOptions o;
  o.pitch_m = rig.camera[0].intrinsics().pitch_y_m;
  for (const auto format : {geometry::CalibrationFormat::OpenCv, geometry::CalibrationFormat::Ros}) {
    const fs::path d = freshDir(format == geometry::CalibrationFormat::Ros ? "ros" : "opencv");
    geometry::writeCalibration(rig, format, d.string());
    EXPECT_EQ(geometry::detectCalibrationFormat(d.string()), format);
    const StereoRig back = geometry::readCalibration(d.string(), o);
    for (int i = 0; i < 2; ++i) {
      EXPECT_EQ(back.camera[i].intrinsics().lens, LensModel::OpenCv);
      EXPECT_NEAR(back.camera[i].intrinsics().focal_m, rig.camera[i].intrinsics().focal_m, 1e-15);
      EXPECT_NEAR(back.camera[i].intrinsics().opencv.k1, rig.camera[i].intrinsics().opencv.k1, 1e-15);
    }
    EXPECT_LT(largestPixelDifference(rig, back, inLeftCamera(rig)), 1e-9) << d;
    fs::remove_all(d);
  }
}

TEST(CalibrationFormats, ATsaiLensIsWrittenAsItsSeriesWithItsDeviationSaid) {
  const StereoRig rig = DefaultRig::rig();  // Tsai's q = 1200
  const fs::path d = freshDir("tsai");
  const auto notes = geometry::writeCalibration(rig, geometry::CalibrationFormat::Ros, d.string());
  ASSERT_GE(notes.size(), 3u);
  EXPECT_NE(notes[0].find("camera 1: Tsai's q written as OpenCV's series"), std::string::npos) << notes[0];
  double deviation_px = 0;
  geometry::openCvCoefficients(rig.camera[0], &deviation_px);
  EXPECT_GT(deviation_px, 0);
  EXPECT_LT(deviation_px, 1e-3);
  geometry::ForeignOptions o;
  o.pitch_m = rig.camera[0].intrinsics().pitch_y_m;
  EXPECT_LT(largestPixelDifference(rig, geometry::readCalibration(d.string(), o), inLeftCamera(rig)), deviation_px * 1.01);
  fs::remove_all(d);
}

TEST(CalibrationFormats, OpenCvsOwnFilesWithoutAnImageSizeNeedOne) {
  // The stereo_calib sample writes M1 D1 M2 D2 and R T (and the rectification), no image size.
  const fs::path d = freshDir("sample");
  {
    cv::FileStorage fi((d / "intrinsics.yml").string(), cv::FileStorage::WRITE);
    const cv::Matx33d K(535.6, 0, 343.2, 0, 535.6, 234.1, 0, 0, 1);
    fi << "M1" << cv::Mat(K) << "D1" << cv::Mat(cv::Matx<double, 1, 5>(-0.26, 0.08, 0, 0, 0)) << "M2" << cv::Mat(K) << "D2"
       << cv::Mat(cv::Matx<double, 1, 5>(-0.25, 0.07, 0, 0, 0));
    cv::FileStorage fe((d / "extrinsics.yml").string(), cv::FileStorage::WRITE);
    fe << "R" << cv::Mat(cv::Matx33d::eye()) << "T" << cv::Mat(cv::Vec3d(-3.33, 0.02, 0.01));
  }
  expectError([&] { geometry::readCalibration(d.string()); }, "intrinsics.yml: holds no image size (image_width, image_height): give it");
  geometry::ForeignOptions o;
  o.width_px = 640, o.height_px = 480;
  const StereoRig rig = geometry::readCalibration(d.string(), o);
  EXPECT_NEAR(rig.camera[1].pose().centre().x(), 3.33, 1e-12);  // x_c2 = x_c1 + T: camera 2 at −T in camera 1's frame
  EXPECT_NEAR(rig.camera[0].intrinsics().focalX_px(), 535.6, 1e-9);
  fs::remove_all(d);
}

TEST(CalibrationFormats, BadForeignFilesAreRefusedWithFileAndKey) {
  const fs::path d = freshDir("bad");
  geometry::writeCalibration(openCvRig(), geometry::CalibrationFormat::Ros, d.string());
  auto rewrite = [&](const std::string& from, const std::string& to) {
    std::ifstream in(d / "left.yaml");
    std::string text((std::istreambuf_iterator<char>(in)), {});
    const auto at = text.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    std::ofstream(d / "left.yaml") << text.substr(0, at) + to + text.substr(at + from.size());
  };
  rewrite("distortion_model: plumb_bob", "distortion_model: equidistant");
  expectError([&] { geometry::readCalibration(d.string()); }, "left.yaml:8:19: distortion_model: 'equidistant': rhecs reads plumb_bob");
  rewrite("distortion_model: equidistant", "distortion_model: plumb_bob");
  rewrite("camera_matrix:", "kamera_matrix:");
  expectError([&] { geometry::readCalibration(d.string()); }, "left.yaml:1:1: camera_matrix: missing");
  fs::remove_all(d);
  expectError([&] { geometry::readCalibration(d.string()); }, "cannot load the calibration file");
  expectError([] { geometry::calibrationFormatNamed("kalibr"); }, "'kalibr' is not a calibration format: rhecs, opencv");
}
