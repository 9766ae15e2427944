// geometry.triangulate_optimal: the L2-optimal point (Hartley–Sturm), by Lindstrom's niter2.
#include "rhecs/domain/beliefs.hpp"
#include "rhecs/domain/triangulation.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::geometry {

class TriangulateOptimal : public Stage {
 public:
  static StageContract contract() {
    return StageContract("geometry.triangulate_optimal",
                         "3-D point per feature: the smallest correction onto the epipolar geometry (Lindstrom 2010), "
                         "then the exact intersection; quality = the correction, px.")
        .input<SensorFeatures>("features", "undistorted features")
        .output<WorldPoints>("points", "world points").namesFrom()
        .resource("rig", "stereo_rig", "the believed rig")
        .stateless();
  }
  explicit TriangulateOptimal(const Config& c) : rig_(c.resource<StereoRigBelief>("rig")->believedRig()) {}
  void process(Frame& f) override {
    f.out("points", triangulateEach(f.in<SensorFeatures>("features"),
                                    [&](const StereoPoint& p) { return triangulateOptimal(rig_, p.at[0], p.at[1]); }));
  }

 private:
  StereoRig rig_;
};

RHECS_REGISTER_STAGE(TriangulateOptimal);

}  // namespace rhecs::geometry
