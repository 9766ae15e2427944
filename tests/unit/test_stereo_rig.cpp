#include <gtest/gtest.h>

#include <sstream>

#include <filesystem>
#include <random>

#include "numeric.hpp"
#include "rhecs/domain/stereo_rig.hpp"

using namespace rhecs;

TEST(StereoRig, JacobianOfGMatchesCentralDifferences) {
  const StereoRig rig = DefaultRig::rig();
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> d(-0.06, 0.06);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d r = DefaultRig::workspaceCentre() + Eigen::Vector3d(d(rng), d(rng), d(rng));
    const Eigen::Matrix<double, 4, 3> J = rig.jacobian(r);
    const auto numeric = test::centralDifferences<4>([&](const Eigen::Vector3d& x) { return *rig.observe(x); }, r);
    EXPECT_LT((J - numeric).norm() / J.norm(), 1e-6);
  }
}

TEST(StereoRig, CalibrationFileRoundTrip) {
  StereoRig rig = DefaultRig::rig();
  TsaiIntrinsics k = rig.camera[1].intrinsics();
  k.centre_x_px = 317.25;
  k.kappa_per_m2 = -900;
  rig.camera[1] = CameraModel(k, rig.camera[1].pose());
  const auto path = std::filesystem::temp_directory_path() / "rhecs_rig_roundtrip.yaml";
  saveStereoRig(rig, path.string());
  const StereoRig back = loadStereoRig(path.string());
  for (int i = 0; i < 2; ++i) {
    EXPECT_DOUBLE_EQ(back.camera[i].intrinsics().centre_x_px, rig.camera[i].intrinsics().centre_x_px);
    EXPECT_DOUBLE_EQ(back.camera[i].intrinsics().kappa_per_m2, rig.camera[i].intrinsics().kappa_per_m2);
    EXPECT_LT((back.camera[i].pose().R - rig.camera[i].pose().R).norm(), 1e-15);
    EXPECT_LT((back.camera[i].pose().T - rig.camera[i].pose().T).norm(), 1e-15);
    const Eigen::Vector3d p = DefaultRig::workspaceCentre();
    EXPECT_LT((*back.camera[i].projectPoint(p) - *rig.camera[i].projectPoint(p)).norm(), 1e-9);
  }
  std::filesystem::remove(path);
}

TEST(StereoRig, TheShippedCalibrationOfTheSimulatedRigIsDefaultRig) {
  // pipelines/calibration/default_rig.yaml calibrates stereo_track.yaml on sim_view's recordings.
  const StereoRig shipped = loadStereoRig(std::string(RHECS_SOURCE_DIR) + "/pipelines/calibration/default_rig.yaml");
  const StereoRig rig = DefaultRig::rig();
  for (int i = 0; i < 2; ++i) {
    EXPECT_LT((shipped.camera[i].pose().R - rig.camera[i].pose().R).norm(), 1e-15);
    EXPECT_LT((shipped.camera[i].pose().T - rig.camera[i].pose().T).norm(), 1e-15);
    const Eigen::Vector3d p = DefaultRig::workspaceCentre() + Eigen::Vector3d(0.02, -0.03, 0.01);
    EXPECT_LT((*shipped.camera[i].projectPoint(p) - *rig.camera[i].projectPoint(p)).norm(), 1e-9);
  }
}

namespace {
/// Reading `text` as rig.yaml fails with a message holding `fragment`.
void expectError(const std::string& text, const std::string& fragment) {
  try {
    stereoRigFromYaml(text, "rig.yaml");
    ADD_FAILURE() << "no error for: " << fragment;
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}
}  // namespace

TEST(StereoRig, BadCalibrationFilesNameFileLineAndKey) {
  std::string good = stereoRigToYaml(DefaultRig::rig());
  std::string bad = good;
  bad.replace(bad.find("focal_m: 0.008"), 14, "focal_m: abc");
  expectError(bad, "rig.yaml:4:14: cameras[0].focal_m: expected a number");
  bad = good;
  bad.replace(bad.find("centre_px: [320, 240]"), 21, "centre_px: [320]");
  expectError(bad, "cameras[0].centre_px: expected a list of 2 numbers");
  expectError("cameras: []\n", "rig.yaml:1:10: cameras: expected a list of exactly 2 cameras");
  expectError("cameras: [\n", "malformed YAML");
  std::string missing = good;
  missing.erase(missing.find("    kappa_per_m2"), missing.find("\n", missing.find("    kappa_per_m2")) - missing.find("    kappa_per_m2") + 1);
  expectError(missing, "cameras[0].kappa_per_m2: missing");
}

namespace {
StereoRig withOpenCvLens(OpenCvDistortion d) {
  StereoRig rig = DefaultRig::rig();
  for (int i = 0; i < 2; ++i) {
    TsaiIntrinsics k = rig.camera[i].intrinsics();
    k.lens = LensModel::OpenCv, k.kappa_per_m2 = 0, k.opencv = d;
    rig.camera[i] = CameraModel(k, rig.camera[i].pose());
  }
  return rig;
}
}  // namespace

TEST(StereoRig, AnOpenCvLensRoundTripsThroughTheFile) {
  const StereoRig rig = withOpenCvLens({-0.28, 0.07, 0.0012, -0.0008, 0.01});
  const StereoRig back = stereoRigFromYaml(stereoRigToYaml(rig), "rig.yaml");
  for (int i = 0; i < 2; ++i) {
    const TsaiIntrinsics& k = back.camera[i].intrinsics();
    ASSERT_EQ(k.lens, LensModel::OpenCv);
    EXPECT_DOUBLE_EQ(k.opencv.k1, -0.28);
    EXPECT_DOUBLE_EQ(k.opencv.p2, -0.0008);
    EXPECT_DOUBLE_EQ(k.opencv.k3, 0.01);
    const Eigen::Vector3d p = DefaultRig::workspaceCentre() + Eigen::Vector3d(0.03, 0.04, -0.02);
    EXPECT_LT((*back.camera[i].projectPoint(p) - *rig.camera[i].projectPoint(p)).norm(), 1e-9);
  }
  // Four coefficients (OpenCV's shortest vector) are k1 k2 p1 p2, k3 = 0.
  std::string four;
  std::istringstream lines(stereoRigToYaml(rig));
  for (std::string line; std::getline(lines, line);) {
    const auto at = line.find(", 0.01]");
    four.append(at == std::string::npos ? line : line.substr(0, at)).append(at == std::string::npos ? "\n" : "]\n");
  }
  EXPECT_EQ(stereoRigFromYaml(four, "rig.yaml").camera[1].intrinsics().opencv.k3, 0.0);
}

TEST(StereoRig, ALensModelIsOneOrTheOtherAndMustInvertWithinTheImage) {
  const std::string opencv = stereoRigToYaml(withOpenCvLens({-0.28, 0.07, 0, 0, 0}));
  std::string bad = opencv;
  bad.replace(bad.find("lens: opencv"), 12, "lens: fisheye");
  expectError(bad, "rig.yaml:8:11: cameras[0].lens: 'fisheye' is not a lens model: tsai or opencv");
  bad = opencv;
  bad.insert(bad.find("    lens: opencv"), "    kappa_per_m2: 1200\n");
  expectError(bad, "cameras[0].kappa_per_m2: is Tsai's; a 'lens: opencv' camera has distortion only");
  std::string tsai = stereoRigToYaml(DefaultRig::rig());
  tsai.insert(tsai.find("    lens: tsai"), "    distortion: [0, 0, 0, 0]\n");
  expectError(tsai, "cameras[0].distortion: is OpenCV's; a 'lens: tsai' camera has kappa_per_m2 only");
  // k1 = −6: r_d = r (1 − 6 r²) turns back (dr_d/dr = 1 − 18 r² = 0) at r = 0.236, short of the
  // image's border (normalised r = 0.30 at the side edges, 0.375 at the corners of 640×480, f = 1067 px).
  expectError(stereoRigToYaml(withOpenCvLens({-6.0, 0, 0, 0, 0})), "the lens polynomial folds over within the image");
}
