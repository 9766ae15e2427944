#pragma once
// What the pipeline believes about its rig and finger, as interfaces a resource can provide.
// A stage asks for a resource that `provides` "stereo_rig" (or "finger"); the simulated world
// provides its nominal (calibrated, imperfect) models, a calibration file provides a measured rig.
#include "rhecs/domain/finger_kinematics.hpp"
#include "rhecs/domain/stereo_rig.hpp"

namespace rhecs {

class StereoRigBelief {
 public:
  virtual ~StereoRigBelief() = default;
  virtual StereoRig believedRig() const = 0;
};

class FingerBelief {
 public:
  virtual ~FingerBelief() = default;
  virtual FingerKinematics believedFinger() const = 0;
};

}  // namespace rhecs
