#include "calibration_error.hpp"

#include <cstdio>
#include <numbers>
#include <random>
#include <stdexcept>

namespace rhecs::sim {

CalibrationErrorBounds CalibrationErrorBounds::level(const std::string& name) {
  const double deg = std::numbers::pi / 180;
  const CalibrationErrorBounds moderate{0.01, 4.0, 0.10, 0.005, 0.5 * deg, 0.0005, 0.5 * deg};
  if (name == "none") return {};
  if (name == "moderate") return moderate;
  if (name == "large") {
    CalibrationErrorBounds b = moderate;
    for (double* v : {&b.focal_rel, &b.centre_px, &b.kappa_rel, &b.position_m, &b.orientation_rad, &b.link_m, &b.joint_offset_rad})
      *v *= 2;
    return b;
  }
  throw std::invalid_argument("calibration error level '" + name + "' is not one of none, moderate, large");
}

Nominal drawNominal(const StereoRig& true_rig, const FingerKinematics& true_finger, const CalibrationErrorBounds& b,
                    std::uint64_t seed) {
  std::mt19937_64 rng(seed * 0x9e3779b97f4a7c15ULL + 0x243f6a8885a308d3ULL);
  auto err = [&](double bound) { return bound > 0 ? std::uniform_real_distribution<double>(-bound, bound)(rng) : 0.0; };
  Nominal n{true_rig, true_finger};
  if (b.focal_rel == 0 && b.centre_px == 0 && b.kappa_rel == 0 && b.position_m == 0 && b.orientation_rad == 0 &&
      b.link_m == 0 && b.joint_offset_rad == 0)
    return n;  // no error: the belief is the truth, exactly
  for (int i = 0; i < 2; ++i) {
    TsaiIntrinsics k = true_rig.camera[i].intrinsics();
    k.focal_m *= 1 + err(b.focal_rel);
    k.centre_x_px += err(b.centre_px);
    k.centre_y_px += err(b.centre_px);
    k.kappa_per_m2 *= 1 + err(b.kappa_rel);
    Eigen::Isometry3d c2w = true_rig.camera[i].pose().cameraToWorld();
    const Eigen::Vector3d dtheta(err(b.orientation_rad), err(b.orientation_rad), err(b.orientation_rad));
    const Eigen::Vector3d dpos(err(b.position_m), err(b.position_m), err(b.position_m));
    if (dtheta.norm() > 0) c2w.linear() = c2w.linear() * Eigen::AngleAxisd(dtheta.norm(), dtheta.normalized()).toRotationMatrix();
    c2w.translation() += dpos;
    n.rig.camera[i] = CameraModel(k, CameraPose::fromCameraToWorld(c2w));
  }
  FingerGeometry g = true_finger.geometry();
  g.l1_m += err(b.link_m);
  g.l2_m += err(b.link_m);
  g.l3_m += err(b.link_m);
  g.l4_m += err(b.link_m);
  for (int j = 0; j < 3; ++j) g.joint_offset_rad[j] += err(b.joint_offset_rad);
  n.finger = FingerKinematics(g, true_finger.limits());
  return n;
}

Nominal systemCalibrated(const Nominal& believed, const StereoRig& true_rig, const FingerKinematics& true_finger,
                         double noise_px, std::uint64_t seed, const SystemCalibrationOptions& options) {
  std::mt19937_64 rng(seed * 0xbf58476d1ce4e5b9ULL + 0x94d049bb133111ebULL);  // not the error draw's stream
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<FingertipObservation> poses;
  // The poses are planned through the belief, as a real rig would; a belief in another world (a
  // stereo calibration's) sees none of them, and the person running it would list them.
  std::vector<Eigen::Vector3d> plan = calibrationPoses(believed.finger, believed.rig);
  if (plan.empty()) plan = calibrationPoses(true_finger, true_rig);
  for (const Eigen::Vector3d& q : plan) {
    FingertipObservation o;
    char name[24];
    std::snprintf(name, sizeof name, "p%02zu", poses.size() + 1);  // control.calibration_poses's names
    o.pose = name;
    o.joints_rad = q;
    // The readings are the commanded pose; the truth is where the true finger is for them.
    const Eigen::Vector3d tip = true_finger.forward(q);
    for (int i = 0; i < 2; ++i)
      if (const auto px = true_rig.camera[i].projectPoint(tip))
        o.pixel_px[i] = *px + noise_px * Eigen::Vector2d(noise(rng), noise(rng));
    poses.push_back(o);
  }
  const SystemCalibration result = calibrateSystem(poses, believed.rig, believed.finger, options);
  return {result.rig, result.finger};
}

}  // namespace rhecs::sim
