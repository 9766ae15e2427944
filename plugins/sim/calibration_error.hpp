#pragma once
// What the pipeline believes: the true rig and finger plus calibration error (domain/README.md §7).
#include <cstdint>
#include <string>

#include "rhecs/domain/finger_kinematics.hpp"
#include "rhecs/domain/stereo_rig.hpp"
#include "rhecs/domain/system_calibration.hpp"

namespace rhecs::sim {

/// Half-widths of the uniform error distributions, per parameter (and per axis).
struct CalibrationErrorBounds {
  double focal_rel = 0, centre_px = 0, kappa_rel = 0, position_m = 0, orientation_rad = 0, link_m = 0,
         joint_offset_rad = 0;
  /// none | moderate | large (domain/README.md §7); throws std::invalid_argument otherwise.
  static CalibrationErrorBounds level(const std::string& name);
};

struct Nominal {
  StereoRig rig;
  FingerKinematics finger;
};

/// Each parameter gets an independent error drawn uniformly in [−bound, +bound] from `seed`.
Nominal drawNominal(const StereoRig& true_rig, const FingerKinematics& true_finger, const CalibrationErrorBounds& bounds,
                    std::uint64_t seed);

/// The belief after the paper's system calibration (paper §9; domain/README.md §8.2), simulated:
/// the finger goes to calibrationPoses (chosen through the belief, as a real rig would), the
/// true fingertip is projected through the true rig with Gaussian pixel noise `noise_px` (the
/// fingertip detector's error) from `seed`, and calibrateSystem corrects the believed finger
/// (and, with options.refine_extrinsics, the right camera) from those observations. It is what
/// `rhecs calibrate system` does with a recording of sim_calibrate_system.yaml, without the
/// rendering. Throws SystemCalibrationError as calibrateSystem does.
Nominal systemCalibrated(const Nominal& believed, const StereoRig& true_rig, const FingerKinematics& true_finger,
                         double noise_px, std::uint64_t seed, const SystemCalibrationOptions& options);

}  // namespace rhecs::sim
