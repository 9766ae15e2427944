// geometry.undistort: distorted pixels → undistorted sensor coordinates, Tsai's model
// (paper eqs. 5–7), through the rig the pipeline believes.
#include "rhecs/domain/beliefs.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::geometry {

class Undistort : public Stage {
 public:
  static StageContract contract() {
    return StageContract("geometry.undistort", "Pixels → undistorted sensor coordinates (Tsai radial model, eqs. 5–7).")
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
        if (p.valid[i]) p.at[i] = undistortSensor(rig_.camera[i].pixelToSensor(p.at[i]), rig_.camera[i].intrinsics().kappa_per_m2);
    f.out("features", std::move(out));
  }

 private:
  StereoRig rig_;
};

RHECS_REGISTER_STAGE(Undistort);

}  // namespace rhecs::geometry
