// geometry.calibration_file: a stereo rig read from a calibration file (the measured belief):
// rhecs's own, OpenCV's stereo_calib pair or ROS's camera_info pair (calibration_formats.hpp).
#include "calibration_formats.hpp"
#include "rhecs/domain/beliefs.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::geometry {

class CalibrationFile : public Resource, public StereoRigBelief {
 public:
  static ResourceContract contract() {
    return ResourceContract("geometry.calibration_file",
                            "A stereo rig calibration read from a file: rhecs's rig file (core/include/rhecs/domain/stereo_rig.hpp), "
                            "or a folder with OpenCV's stereo_calib intrinsics.yml + extrinsics.yml, or with ROS camera_info "
                            "left.yaml + right.yaml (their world frame: the left camera's).")
        .provides("stereo_rig")
        .requiredParam<std::string>("file", "path of the calibration file, or of the folder of an OpenCV or ROS pair")
        .param("pitch_m", 6.0e-6, "OpenCV and ROS files: the nominal pixel pitch that turns f in pixels into focal_m").range(1e-7, 1e-4).unit("m")
        .param("size_px", std::vector<double>{}, "OpenCV's files (they hold no image size, unless rhecs wrote them): width height").unit("px");
  }
  explicit CalibrationFile(const Config& c) : rig_(readCalibration(c.param<std::string>("file"), foreign(c))) {}
  StereoRig believedRig() const override { return rig_; }

 private:
  static ForeignOptions foreign(const Config& c) {
    ForeignOptions o;
    o.pitch_m = c.param<double>("pitch_m");
    const auto size = c.param<std::vector<double>>("size_px");
    if (!size.empty() && size.size() != 2) throw ConfigError("size_px: expected [width, height], or none");
    if (size.size() == 2) o.width_px = static_cast<int>(size[0]), o.height_px = static_cast<int>(size[1]);
    return o;
  }

  StereoRig rig_;
};

RHECS_REGISTER_RESOURCE(CalibrationFile);
RHECS_PLUGIN(geometry) {}

}  // namespace rhecs::geometry
