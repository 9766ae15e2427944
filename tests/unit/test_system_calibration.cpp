// System calibration (system_calibration.hpp; paper §9, domain/README.md §8.2) against the
// simulated truth: the default rig and the simulator's finger (plugins/sim/world.cpp: the
// default FingerKinematics, its base at the origin), observations projected from the true
// fingertip through the true rig, a perturbed starting model; refusals; the pose log; and, as a
// study, the reach error left by the simulator's `large` calibration errors.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>

#include "calibration_error.hpp"
#include "rhecs/domain/system_calibration.hpp"
#include "rhecs/domain/triangulation.hpp"

using namespace rhecs;

namespace {
constexpr double kDeg = 3.14159265358979323846 / 180;
constexpr double kNoisePx = 0.1;

FingerKinematics trueFinger() { return FingerKinematics(); }  // sim.world without a finger_file
StereoRig trueRig() { return DefaultRig::rig(); }

/// The true fingertip's pixels in both cameras for each pose, with Gaussian noise of sigma_px.
std::vector<FingertipObservation> observe(const std::vector<Eigen::Vector3d>& q, const StereoRig& rig,
                                          const FingerKinematics& finger, double sigma_px, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma_px);
  std::vector<FingertipObservation> out;
  for (size_t i = 0; i < q.size(); ++i) {
    FingertipObservation o;
    o.pose = (i < 10 ? "p0" : "p") + std::to_string(i), o.joints_rad = q[i];
    const Eigen::Vector4d g = *rig.observe(finger.forward(q[i]));
    for (int c = 0; c < 2; ++c) o.pixel_px[c] = Eigen::Vector2d(g[2 * c] + noise(rng), g[2 * c + 1] + noise(rng));
    out.push_back(o);
  }
  return out;
}

/// The starting belief: base 5 mm off, tilted about 1°, joint offsets about 1° (base_rz as the truth's: the gauge).
FingerKinematics perturbedFinger(const FingerKinematics& truth) {
  FingerGeometry g = truth.geometry();
  g.base_m += Eigen::Vector3d(0.003, -0.003, 0.0025);
  g.base_rotation_rad += Eigen::Vector3d(0.8 * kDeg, -1.0 * kDeg, 0.0);
  g.joint_offset_rad += Eigen::Vector3d(1.0 * kDeg, -0.8 * kDeg, 1.2 * kDeg);
  return FingerKinematics(g, truth.limits());
}

/// The truth's value of each estimated parameter (ParameterEstimate's names).
double truthOf(const std::string& name, const FingerKinematics& finger, const StereoRig& rig) {
  const FingerGeometry& g = finger.geometry();
  const Eigen::Matrix3d R_rel = rig.camera[1].pose().R.transpose() * rig.camera[0].pose().R;
  const Eigen::Vector3d t_rel = rig.camera[1].pose().T - R_rel * rig.camera[0].pose().T;
  const Eigen::AngleAxisd a(R_rel);
  const Eigen::Vector3d w = a.angle() * a.axis();
  const std::pair<const char*, double> table[] = {
      {"base_x_m", g.base_m.x()}, {"base_y_m", g.base_m.y()}, {"base_z_m", g.base_m.z()},
      {"base_rx_rad", g.base_rotation_rad.x()}, {"base_ry_rad", g.base_rotation_rad.y()},
      {"joint_offset_1_rad", g.joint_offset_rad[0]}, {"joint_offset_2_rad", g.joint_offset_rad[1]},
      {"joint_offset_3_rad", g.joint_offset_rad[2]}, {"l2_m", g.l2_m}, {"l3_m", g.l3_m}, {"l4_m", g.l4_m},
      {"right_rx_rad", w.x()}, {"right_ry_rad", w.y()}, {"right_rz_rad", w.z()},
      {"right_tx_m", t_rel.x()}, {"right_ty_m", t_rel.y()}, {"right_tz_m", t_rel.z()}};
  for (const auto& [n, v] : table)
    if (name == n) return v;
  for (int c = 0; c < 2; ++c) {
    const TsaiIntrinsics& k = rig.camera[c].intrinsics();
    const std::string i = std::to_string(c + 1);
    if (name == "focal_" + i + "_m") return k.focal_m;
    if (name == "centre_x_" + i + "_px") return k.centre_x_px;
    if (name == "centre_y_" + i + "_px") return k.centre_y_px;
  }
  ADD_FAILURE() << "no truth for " << name;
  return 0;
}

/// The right camera moved 1° and 5 mm (camera → world), as a stereo calibration's error.
StereoRig perturbedRight(const StereoRig& truth) {
  StereoRig rig = truth;
  Eigen::Isometry3d c2w = truth.camera[1].pose().cameraToWorld();
  c2w.linear() = c2w.linear() * Eigen::AngleAxisd(1.0 * kDeg, Eigen::Vector3d(0.6, -0.48, 0.64)).toRotationMatrix();
  c2w.translation() += Eigen::Vector3d(0.003, -0.003, 0.0025);
  rig.camera[1].setPose(CameraPose::fromCameraToWorld(c2w));
  return rig;
}

SystemCalibrationError refusal(const std::vector<FingertipObservation>& obs, const SystemCalibrationOptions& o = {}) {
  try {
    calibrateSystem(obs, trueRig(), perturbedFinger(trueFinger()), o);
  } catch (const SystemCalibrationError& e) {
    return e;
  }
  ADD_FAILURE() << "not refused";
  return SystemCalibrationError(SystemCalibrationErrorCode::InvalidInput, "not refused");
}

std::vector<FingertipObservation> standardObservations(double sigma_px = kNoisePx, std::uint64_t seed = 7) {
  return observe(calibrationPoses(trueFinger(), trueRig()), trueRig(), trueFinger(), sigma_px, seed);
}
}  // namespace

TEST(SystemCalibration, PosesSpanTheLimitsWithTheirMarginInsideBothImages) {
  const FingerKinematics f = trueFinger();
  const StereoRig rig = trueRig();
  const auto q = calibrationPoses(f, rig, 3, 0.15);
  ASSERT_EQ(q.size(), 27u);  // the default rig sees the whole 3×3×3 grid
  EXPECT_EQ(q, calibrationPoses(f, rig, 3, 0.15));
  for (const auto& x : q) {
    EXPECT_TRUE(((x.array() >= f.limits().min_rad.array() + 0.15 - 1e-12) && (x.array() <= f.limits().max_rad.array() - 0.15 + 1e-12)).all());
    const auto g = rig.observe(f.forward(x));
    ASSERT_TRUE(g);
    EXPECT_TRUE(rig.camera[0].inImage(g->head<2>()) && rig.camera[1].inImage(g->tail<2>()));
  }
  EXPECT_DOUBLE_EQ(q.front()[0], f.limits().min_rad[0] + 0.15);
  EXPECT_DOUBLE_EQ(q.back()[2], f.limits().max_rad[2] - 0.15);
  // A rig that sees only part of the workspace cuts the grid.
  StereoRig narrow = rig;
  TsaiIntrinsics k = narrow.camera[0].intrinsics();
  k.focal_m *= 4;
  narrow.camera[0] = CameraModel(k, narrow.camera[0].pose());
  EXPECT_LT(calibrationPoses(f, narrow).size(), 27u);
  EXPECT_THROW(calibrationPoses(f, rig, 0), std::invalid_argument);
  EXPECT_THROW(calibrationPoses(f, rig, 3, 1.3), std::invalid_argument);
}

TEST(SystemCalibration, NoiseFreeRecoversTheTruthToRounding) {
  const FingerKinematics truth = trueFinger();
  const SystemCalibration c = calibrateSystem(standardObservations(0.0), trueRig(), perturbedFinger(truth));
  ASSERT_EQ(c.parameters.size(), 8u);
  for (const auto& p : c.parameters) EXPECT_NEAR(p.value, truthOf(p.name, truth, trueRig()), 1e-9) << p.name;
  EXPECT_LT(c.rms_px, 1e-6);
  EXPECT_GT(c.initial_rms_px, 2.0);  // 5 mm and 1° are pixels
  EXPECT_EQ(c.residuals.size(), 27u);
  EXPECT_EQ(c.residuals[3].pose, "p03");
  EXPECT_EQ(c.finger.geometry().l1_m, truth.geometry().l1_m);
  EXPECT_EQ(c.finger.limits().max_rad, truth.limits().max_rad);
  EXPECT_GT(c.relative_eigenvalue, 1e-6);
}

TEST(SystemCalibration, NoisyRecoveryIsWithinItsReportedDeviations) {
  const FingerKinematics truth = trueFinger();
  const SystemCalibration c = calibrateSystem(standardObservations(), trueRig(), perturbedFinger(truth));
  // Per pixel pair: E|e|² = 2σ² (m − P)/m with m = 108 coordinates, P = 8; ±0.025 px is about 2.5σ of it.
  EXPECT_NEAR(c.rms_px, kNoisePx * std::sqrt(2.0 * (108 - 8) / 108), 0.025);
  for (const auto& p : c.parameters) {
    const double error = p.value - truthOf(p.name, truth, trueRig());
    EXPECT_LT(std::abs(error), 4 * p.std) << p.name << " σ " << p.std;
    EXPECT_LT(std::abs(error), p.name.back() == 'm' ? 0.2e-3 : 1e-3) << p.name;  // 0.2 mm, 1 mrad
    EXPECT_GT(p.std, 0.0) << p.name;
  }
  double worst_px = 0;
  for (const auto& r : c.residuals) worst_px = std::max({worst_px, r.error_px[0].norm(), r.error_px[1].norm()});
  EXPECT_LT(worst_px, 6 * kNoisePx);
}

TEST(SystemCalibration, ReportedDeviationsMatchTheScatterOverSeeds) {
  // Σ (error/σ)² over the parameters and 30 noise draws: χ² with 240 degrees of freedom,
  // mean 1 per term, the 5–95 % band of the mean about [0.86, 1.15] (wider for correlated terms).
  const FingerKinematics truth = trueFinger();
  double sum = 0;
  int n = 0;
  for (std::uint64_t seed = 100; seed < 130; ++seed) {
    const SystemCalibration c = calibrateSystem(standardObservations(kNoisePx, seed), trueRig(), perturbedFinger(truth));
    for (const auto& p : c.parameters) {
      const double z = (p.value - truthOf(p.name, truth, trueRig())) / p.std;
      sum += z * z, ++n;
    }
  }
  if (std::getenv("RHECS_TEST_VERBOSE")) std::printf("mean (error/σ)² over %d estimates: %.3f\n", n, sum / n);
  EXPECT_GT(sum / n, 0.7);
  EXPECT_LT(sum / n, 1.35);
}

TEST(SystemCalibration, BaseRzIsTheGaugeOfTheFirstOffset) {
  // A start rotated about the θ1 axis: base_rz_rad is held, joint_offset_1_rad absorbs it, and
  // the calibrated fingertip is the true one.
  FingerGeometry g = perturbedFinger(trueFinger()).geometry();
  g.base_rotation_rad.z() = 2 * kDeg;
  const FingerKinematics start(g, trueFinger().limits());
  const SystemCalibration c = calibrateSystem(standardObservations(0.0), trueRig(), start);
  // The tilt turns the base about the start's own x and y axes, never about its θ1 axis: the
  // rotation vector's z moves only at second order (1° × 2°).
  EXPECT_NEAR(c.finger.geometry().base_rotation_rad.z(), 2 * kDeg, 1e-3);
  EXPECT_NEAR(c.finger.geometry().joint_offset_rad[0], -2 * kDeg, 1e-3);
  for (const auto& q : calibrationPoses(trueFinger(), trueRig(), 4, 0.2))
    EXPECT_LT((c.finger.forward(q) - trueFinger().forward(q)).norm(), 1e-9);
}

TEST(SystemCalibration, RefineLinksRecoversTheLinks) {
  const FingerKinematics truth = trueFinger();
  FingerGeometry g = perturbedFinger(truth).geometry();
  g.l2_m += 0.001, g.l3_m -= 0.0008, g.l4_m += 0.0006;
  SystemCalibrationOptions o;
  o.refine_links = true;
  const SystemCalibration c = calibrateSystem(standardObservations(0.0), trueRig(), FingerKinematics(g, truth.limits()), o);
  ASSERT_EQ(c.parameters.size(), 11u);
  for (const auto& p : c.parameters) EXPECT_NEAR(p.value, truthOf(p.name, truth, trueRig()), 1e-9) << p.name;
}

TEST(SystemCalibration, RefineExtrinsicsRecoversTheRightCamera) {
  const FingerKinematics truth = trueFinger();
  const StereoRig start = perturbedRight(trueRig());
  SystemCalibrationOptions o;
  o.refine_extrinsics = true;
  for (double sigma : {0.0, kNoisePx}) {
    const SystemCalibration c = calibrateSystem(standardObservations(sigma), start, perturbedFinger(truth), o);
    ASSERT_EQ(c.parameters.size(), 14u);
    for (const auto& p : c.parameters) {
      const double error = p.value - truthOf(p.name, truth, trueRig());
      if (sigma == 0) EXPECT_LT(std::abs(error), 1e-9) << p.name;
      else EXPECT_LT(std::abs(error), 4 * p.std) << p.name << " σ " << p.std;
    }
    const Eigen::Vector3d centre = c.rig.camera[1].pose().centre(), true_centre = trueRig().camera[1].pose().centre();
    EXPECT_LT((centre - true_centre).norm(), sigma == 0 ? 1e-9 : 2e-3);
    EXPECT_EQ(c.rig.camera[0].pose().T, start.camera[0].pose().T);  // the left camera fixes the world
  }
}

TEST(SystemCalibration, RefineIntrinsicsRecoversFocalLengthsAndCentres) {
  const FingerKinematics truth = trueFinger();
  StereoRig start = trueRig();
  const double df[2] = {0.015, -0.01}, dc[2][2] = {{4, -3}, {-5, 6}};
  for (int c = 0; c < 2; ++c) {
    TsaiIntrinsics k = start.camera[c].intrinsics();
    k.focal_m *= 1 + df[c], k.centre_x_px += dc[c][0], k.centre_y_px += dc[c][1];
    start.camera[c] = CameraModel(k, start.camera[c].pose());
  }
  SystemCalibrationOptions o;
  o.refine_intrinsics = o.refine_links = true;
  for (double sigma : {0.0, kNoisePx}) {
    const SystemCalibration c = calibrateSystem(standardObservations(sigma), start, perturbedFinger(truth), o);
    ASSERT_EQ(c.parameters.size(), 17u);
    for (const auto& p : c.parameters) {
      const double error = p.value - truthOf(p.name, truth, trueRig());
      if (sigma == 0) EXPECT_LT(std::abs(error), p.name.back() == 'x' ? 1e-6 : 1e-9) << p.name;  // px, or m and rad
      else EXPECT_LT(std::abs(error), 4 * p.std) << p.name << " σ " << p.std;
    }
    EXPECT_GT(c.relative_eigenvalue, 1e-8);  // poorly conditioned, but constrained
  }
}

TEST(SystemCalibration, LinksWithExtrinsicsLeaveTheScaleFree) {
  SystemCalibrationOptions o;
  o.refine_links = o.refine_extrinsics = true;
  const SystemCalibrationError e = refusal(standardObservations(), o);
  EXPECT_EQ(e.code(), SystemCalibrationErrorCode::Degenerate);
  EXPECT_NE(std::string(e.what()).find("nothing fixes the scale"), std::string::npos) << e.what();
}

TEST(SystemCalibration, RefusesTooFewPoses) {
  auto obs = standardObservations();
  obs.resize(7);
  SystemCalibrationError e = refusal(obs);
  EXPECT_EQ(e.code(), SystemCalibrationErrorCode::TooFewPoses);
  EXPECT_NE(std::string(e.what()).find("7 poses; at least 8"), std::string::npos) << e.what();
  SystemCalibrationOptions o;
  o.min_poses = 1;
  obs.resize(2);  // 8 coordinates for 8 parameters
  e = refusal(obs, o);
  EXPECT_EQ(e.code(), SystemCalibrationErrorCode::TooFewPoses);
  EXPECT_NE(std::string(e.what()).find("at least 3 poses"), std::string::npos) << e.what();
}

TEST(SystemCalibration, RefusesPosesThatShareTheFirstJoint) {
  std::vector<Eigen::Vector3d> q;
  for (const auto& x : calibrationPoses(trueFinger(), trueRig(), 4)) q.emplace_back(0.3, x[1], x[2]);
  std::sort(q.begin(), q.end(), [](const auto& a, const auto& b) { return std::lexicographical_compare(a.begin(), a.end(), b.begin(), b.end()); });
  q.erase(std::unique(q.begin(), q.end()), q.end());
  const SystemCalibrationError e = refusal(observe(q, trueRig(), trueFinger(), kNoisePx, 3));
  EXPECT_EQ(e.code(), SystemCalibrationErrorCode::Degenerate);
  const std::string m = e.what();
  EXPECT_NE(m.find("the poses do not constrain"), std::string::npos) << m;
  EXPECT_NE(m.find("at the start"), std::string::npos) << m;
  EXPECT_NE(m.find("every pose has the same q1 (0.3 rad)"), std::string::npos) << m;
  if (std::getenv("RHECS_TEST_VERBOSE")) std::printf("%s\n", m.c_str());
}

TEST(SystemCalibration, RefusesAnUnseenPoseNamingIt) {
  auto obs = standardObservations();
  obs[7].pixel_px[1].reset();
  const SystemCalibrationError e = refusal(obs);
  EXPECT_EQ(e.code(), SystemCalibrationErrorCode::Unseen);
  EXPECT_NE(std::string(e.what()).find("pose 'p07': the fingertip was not seen by camera 2 (right)"), std::string::npos) << e.what();
}

TEST(SystemCalibration, RefusesInvalidInput) {
  auto obs = standardObservations();
  obs[4].pose = obs[2].pose;
  SystemCalibrationError e = refusal(obs);
  EXPECT_EQ(e.code(), SystemCalibrationErrorCode::InvalidInput);
  EXPECT_NE(std::string(e.what()).find("pose 'p02' (#5): the name is also pose #3's"), std::string::npos) << e.what();
  obs = standardObservations();
  obs[1].joints_rad[2] = std::nan("");
  EXPECT_EQ(refusal(obs).code(), SystemCalibrationErrorCode::InvalidInput);
  obs = standardObservations();
  obs[1].pixel_px[0]->x() = INFINITY;
  EXPECT_EQ(refusal(obs).code(), SystemCalibrationErrorCode::InvalidInput);
}

// A finger file that knows nothing of the rig's world (a stereo calibration's world is the left
// camera's): the start is first aligned to the triangulated tips (Umeyama), then refined.
TEST(SystemCalibration, AStartFarFromTheCamerasIsFirstAlignedToThem) {
  const FingerKinematics truth = trueFinger();
  FingerGeometry g = truth.geometry();
  g.base_m = Eigen::Vector3d(2.0, -0.5, 0.3);           // behind both cameras (at x = 1.0)
  g.base_rotation_rad = Eigen::Vector3d(0.4, -0.2, 1.6);  // and turned by 1.7 rad
  g.joint_offset_rad = Eigen::Vector3d(0.02, -0.015, 0.01);
  const SystemCalibration c = calibrateSystem(standardObservations(0.0), trueRig(), FingerKinematics(g, truth.limits()));
  EXPECT_TRUE(std::isinf(c.initial_rms_px));  // the given start does not project
  EXPECT_LT(c.rms_px, 1e-6);
  const Eigen::Vector3d q(0.3, 0.4, -0.5);
  EXPECT_LT((c.finger.forward(q) - truth.forward(q)).norm(), 1e-9);
  // θ1's offset takes the base's turn about its own axis (the gauge): the tip is the truth's.
  EXPECT_LT((c.finger.geometry().base_m - truth.geometry().base_m).norm(), 1e-9);
}

TEST(SystemCalibration, RefusesAStartThatDoesNotProjectWhereNoAlignmentHelps) {
  FingerGeometry g = trueFinger().geometry();
  g.base_m.x() = 2.0;  // behind both cameras (at x = 1.0)
  StereoRig twins = trueRig();
  twins.camera[1] = twins.camera[0];  // one camera twice: parallel rays, nothing triangulates
  auto poses = observe(calibrationPoses(trueFinger(), twins), twins, trueFinger(), 0.0, 7);
  try {
    calibrateSystem(poses, twins, FingerKinematics(g, JointLimits{}));
    FAIL() << "not refused";
  } catch (const SystemCalibrationError& e) {
    EXPECT_EQ(e.code(), SystemCalibrationErrorCode::NoConvergence);
    EXPECT_NE(std::string(e.what()).find("pose 'p00': the starting finger's tip does not project into camera 1 (left)"), std::string::npos) << e.what();
  }
}

TEST(SystemCalibration, CsvRoundTripIsBitExact) {
  auto obs = standardObservations(kNoisePx, 11);
  obs[5].pixel_px[0].reset();
  obs[6].joints_rad[1] = -0.1 + 1e-17;  // not a short decimal
  std::string text = std::string(kObservationCsvHeader) + "\n";
  for (const auto& o : obs) text += observationCsvRow(o) + "\n";
  EXPECT_NE(text.find("\np05,"), std::string::npos);
  EXPECT_NE(text.find(",,,"), std::string::npos);  // camera 1's empty cells
  const auto back = observationsFromCsv(text, "poses.csv");
  ASSERT_EQ(back.size(), obs.size());
  for (size_t i = 0; i < obs.size(); ++i) {
    EXPECT_EQ(back[i].pose, obs[i].pose);
    EXPECT_EQ(std::memcmp(back[i].joints_rad.data(), obs[i].joints_rad.data(), sizeof(double) * 3), 0);
    for (int c = 0; c < 2; ++c) {
      ASSERT_EQ(back[i].pixel_px[c].has_value(), obs[i].pixel_px[c].has_value());
      if (obs[i].pixel_px[c]) {
        EXPECT_EQ(std::memcmp(back[i].pixel_px[c]->data(), obs[i].pixel_px[c]->data(), sizeof(double) * 2), 0);
      }
    }
  }
  EXPECT_EQ(observationsFromCsv(std::string(kObservationCsvHeader) + "\r\na,1,2,3,4,5,6,7\r\n", "x").size(), 1u);
  EXPECT_TRUE(observationsFromCsv(kObservationCsvHeader, "x").empty());
  FingertipObservation bad = obs[0];
  bad.pose = "a,b";
  EXPECT_THROW(observationCsvRow(bad), std::invalid_argument);
  bad = obs[0];
  bad.joints_rad[0] = NAN;
  EXPECT_THROW(observationCsvRow(bad), std::invalid_argument);
}

TEST(SystemCalibration, CsvErrorsNameTheFileAndLine) {
  const std::string h = std::string(kObservationCsvHeader) + "\n";
  const auto expectError = [](const std::string& text, const std::string& message) {
    try {
      observationsFromCsv(text, "poses.csv");
      ADD_FAILURE() << "accepted: " << text;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
    }
  };
  expectError("", "poses.csv:1: the header is ''; a pose log starts with pose,q1_rad");
  expectError("pose,q1,q2\n", "poses.csv:1: the header is 'pose,q1,q2'");
  expectError(h + "a,1,2,3,4,5,6,7\nb,1,x,3,4,5,6,7\n", "poses.csv:3: q2_rad is 'x', not a finite number");
  expectError(h + "a,1,2,3,4,5,6\n", "poses.csv:2: 7 fields; a row has 8: pose,q1_rad");
  expectError(h + "a,1,2,3,4,,6,7\n", "poses.csv:2: u1_px and v1_px: both numbers, or both empty");
  expectError(h + "a,1,2,3,4,5,6,7\na,1,2,3,4,5,6,7\n", "poses.csv:3: pose 'a' again (first at line 2)");
  expectError(h + ",1,2,3,4,5,6,7\n", "poses.csv:2: the pose has no name");
  expectError(h + "a,1,2,3,4,5,6,7\n\nb,1,2,3,4,5,6,7\n", "poses.csv:3: an empty line");
  expectError(h + "a,1,2,nan,4,5,6,7\n", "poses.csv:2: q3_rad is 'nan', not a finite number");
  expectError(h + "a,1,2,3, 4,5,6,7\n", "poses.csv:2: u1_px is ' 4'");
}

namespace {
/// The model-based reach error's core at joint readings q: the true fingertip's true pixels
/// triangulated through the believed rig, against the believed finger's forward kinematics.
double reachErrorM(const Eigen::Vector3d& q, const FingerKinematics& finger, const StereoRig& rig) {
  const Eigen::Vector4d px = *trueRig().observe(trueFinger().forward(q));
  const Triangulated t = triangulateMidpoint(rig.camera[0].backProject(px.head<2>()), rig.camera[1].backProject(px.tail<2>()));
  return (*t.point_m - finger.forward(q)).norm();
}

struct Figures {
  std::vector<double> centre_mm, edge_mm;
  void add(const Eigen::Vector3d& q, double error_m) {
    const bool centre = (trueFinger().forward(q) - DefaultRig::workspaceCentre()).norm() <= 0.05;
    (centre ? centre_mm : edge_mm).push_back(error_m * 1e3);
  }
  static double median(std::vector<double> v) {
    if (v.empty()) return NAN;
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    return v[v.size() / 2];
  }
  static double max(const std::vector<double>& v) { return v.empty() ? NAN : *std::max_element(v.begin(), v.end()); }
  std::string row() const {
    std::vector<double> all = centre_mm;
    all.insert(all.end(), edge_mm.begin(), edge_mm.end());
    char b[160];
    std::snprintf(b, sizeof b, "median %6.2f max %6.2f | centre median %6.2f max %6.2f | edges median %6.2f max %6.2f mm",
                  median(all), max(all), median(centre_mm), max(centre_mm), median(edge_mm), max(edge_mm));
    return b;
  }
};
}  // namespace

// The study of domain/README.md §8.2: the simulator's `large` calibration errors (sim::drawNominal,
// as sim.world draws them) over 10 seeds; the pose set planned with the believed model, observed
// by the true rig with 0.1 px noise; the reach error over a 6×6×6 grid of test poses, before and
// after calibrating with each option set. Rerun: build/bin/test_domain --gtest_filter='SystemCalibrationStudy.*'
TEST(SystemCalibrationStudy, LargeErrorsReachErrorOverTenSeeds) {
  const auto test_q = calibrationPoses(trueFinger(), trueRig(), 6, 0.1);
  const auto options = [](bool links, bool extrinsics, bool intrinsics) {
    SystemCalibrationOptions o;
    o.refine_links = links, o.refine_extrinsics = extrinsics, o.refine_intrinsics = intrinsics;
    return o;
  };
  const std::vector<std::pair<const char*, SystemCalibrationOptions>> sets = {
      {"base + offsets", options(false, false, false)}, {"+ links", options(true, false, false)},
      {"+ extrinsics", options(false, true, false)},     {"+ both", options(true, true, false)},
      {"+ intrinsics", options(false, false, true)},     {"+ extr. + intr.", options(false, true, true)},
      {"+ links + intr.", options(true, false, true)}};
  const size_t S = sets.size();
  Figures before;
  std::vector<Figures> after(S);
  std::vector<int> refused(S, 0);
  std::vector<double> rms(S, 0.0), weakest(S, 1.0);
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    const sim::Nominal n = sim::drawNominal(trueRig(), trueFinger(), sim::CalibrationErrorBounds::level("large"), seed);
    const auto obs = observe(calibrationPoses(n.finger, n.rig), trueRig(), trueFinger(), kNoisePx, seed);
    for (const auto& q : test_q) before.add(q, reachErrorM(q, n.finger, n.rig));
    for (size_t s = 0; s < S; ++s) {
      try {
        const SystemCalibration c = calibrateSystem(obs, n.rig, n.finger, sets[s].second);
        rms[s] = std::max(rms[s], c.rms_px), weakest[s] = std::min(weakest[s], c.relative_eigenvalue);
        for (const auto& q : test_q) after[s].add(q, reachErrorM(q, c.finger, c.rig));
      } catch (const SystemCalibrationError& e) {
        ++refused[s];
        if (seed == 1) std::printf("  %-15s seed 1: %s\n", sets[s].first, e.what());
      }
    }
  }
  std::printf("reach error, `large` errors, 10 seeds, %zu test poses each (centre: ≤ 50 mm from the workspace centre)\n",
              test_q.size());
  std::printf("  %-15s %s\n", "uncalibrated", before.row().c_str());
  for (size_t s = 0; s < S; ++s)
    std::printf("  %-15s %s | worst rms %.3f px, smallest relative eigenvalue %.1e, refused %d/10\n", sets[s].first,
                after[s].row().c_str(), rms[s], weakest[s], refused[s]);
  for (size_t s = 0; s < S; ++s) EXPECT_EQ(refused[s], s == 3 ? 10 : 0) << sets[s].first;  // + both: the scale is free
  EXPECT_LT(Figures::median(after[0].centre_mm), Figures::median(before.centre_mm));
  EXPECT_LT(Figures::median(after[2].centre_mm), 1.0);  // + extrinsics: ≤ 1 mm at the centre (median)
}
