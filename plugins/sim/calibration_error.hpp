#pragma once
// What the pipeline believes: the true rig and finger plus calibration error (domain/README.md §7).
#include <cstdint>
#include <string>

#include "rhecs/domain/finger_kinematics.hpp"
#include "rhecs/domain/stereo_rig.hpp"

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

}  // namespace rhecs::sim
