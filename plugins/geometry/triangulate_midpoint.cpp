// geometry.triangulate_midpoint: the paper's method, the midpoint of the closest approach of the rays.
#include "rhecs/domain/beliefs.hpp"
#include "rhecs/domain/triangulation.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::geometry {

class TriangulateMidpoint : public Stage {
 public:
  static StageContract contract() {
    return StageContract("geometry.triangulate_midpoint",
                         "3-D point per feature: midpoint of the shortest segment between the two rays (paper §5); "
                         "quality = the gap between the rays, m.")
        .input<SensorFeatures>("features", "undistorted features")
        .output<WorldPoints>("points", "world points").namesFrom()
        .resource("rig", "stereo_rig", "the believed rig")
        .stateless();
  }
  explicit TriangulateMidpoint(const Config& c) : rig_(c.resource<StereoRigBelief>("rig")->believedRig()) {}
  void process(Frame& f) override {
    f.out("points", triangulateEach(f.in<SensorFeatures>("features"), [&](const StereoPoint& p) {
            return triangulateMidpoint(rig_.camera[0].rayThroughSensor(p.at[0]), rig_.camera[1].rayThroughSensor(p.at[1]));
          }));
  }

 private:
  StereoRig rig_;
};

RHECS_REGISTER_STAGE(TriangulateMidpoint);

}  // namespace rhecs::geometry
