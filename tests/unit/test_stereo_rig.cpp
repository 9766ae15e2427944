#include <gtest/gtest.h>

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

TEST(StereoRig, BadCalibrationFilesNameFileLineAndKey) {
  std::string good = stereoRigToYaml(DefaultRig::rig());
  auto expectError = [](const std::string& text, const std::string& fragment) {
    try {
      stereoRigFromYaml(text, "rig.yaml");
      ADD_FAILURE() << "no error for: " << fragment;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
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
