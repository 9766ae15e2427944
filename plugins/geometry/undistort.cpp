// geometry.undistort: distorted pixels → undistorted sensor coordinates through the rig the
// pipeline believes, by whichever lens model its file holds: Tsai's (paper eqs. 5–7, closed form)
// or OpenCV's (k1 k2 p1 p2 k3, inverted by Newton's method).
#include "rhecs/domain/beliefs.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::geometry {

class Undistort : public Stage {
 public:
  static StageContract contract() {
    return StageContract("geometry.undistort", "Pixels → undistorted sensor coordinates by the believed rig's lens model: Tsai's radial q (eqs. 5–7) or "
                         "OpenCV's k1 k2 p1 p2 k3, as its calibration file holds.")
        .input<PixelFeatures>("features", "detected features, distorted pixels")
        .output<SensorFeatures>("features", "the same features, undistorted sensor coordinates (m)").namesFrom()
        .resource("rig", "stereo_rig", "the believed rig (its intrinsics are used)")
        .stateless();
  }
  explicit Undistort(const Config& c) : rig_(c.resource<StereoRigBelief>("rig")->believedRig()) {}

  void process(Frame& f) override {
    const PixelFeatures& in = f.in<PixelFeatures>("features");
    SensorFeatures out;
    out.points = in.points;
    for (StereoPoint& p : out.points)
      for (int i = 0; i < 2; ++i)
        if (p.valid[i]) undistortOne(f, p, i);
    f.out("features", std::move(out));
  }

 private:
  void undistortOne(const Frame& f, StereoPoint& p, int i) const {
    const auto u = rig_.camera[i].undistortPixel(p.at[i]);
    if (!u) {  // an OpenCV lens beyond the image its file was checked over: no undistorted point
      f.log().warn(p.name + " in camera " + std::to_string(i + 1) + " lies where the rig's lens model does not invert; dropped");
      p.valid[i] = false;
      return;
    }
    p.at[i] = *u;
  }

  StereoRig rig_;
};

RHECS_REGISTER_STAGE(Undistort);

}  // namespace rhecs::geometry
