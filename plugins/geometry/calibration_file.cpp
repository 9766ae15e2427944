// geometry.calibration_file: a stereo rig read from a calibration file (the measured belief).
#include "rhecs/domain/beliefs.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::geometry {

class CalibrationFile : public Resource, public StereoRigBelief {
 public:
  static ResourceContract contract() {
    return ResourceContract("geometry.calibration_file", "A stereo rig calibration read from a YAML file "
                                                         "(format: core/include/rhecs/domain/stereo_rig.hpp).")
        .provides("stereo_rig")
        .requiredParam<std::string>("file", "path of the calibration file");
  }
  explicit CalibrationFile(const Config& c) : rig_(loadStereoRig(c.param<std::string>("file"))) {}
  StereoRig believedRig() const override { return rig_; }

 private:
  StereoRig rig_;
};

RHECS_REGISTER_RESOURCE(CalibrationFile);
RHECS_PLUGIN(geometry) {}

}  // namespace rhecs::geometry
