// geometry.triangulate_dlt: the linear (DLT) method, as cv::triangulatePoints computes it.
#include "dlt.hpp"
#include "rhecs/domain/beliefs.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::geometry {

class TriangulateDlt : public Stage {
 public:
  static StageContract contract() {
    return StageContract("geometry.triangulate_dlt",
                         "3-D point per feature: linear triangulation (DLT) on normalised coordinates, as cv::triangulatePoints; "
                         "quality = the reprojection error in camera 1, px.")
        .input<SensorFeatures>("features", "undistorted features")
        .output<WorldPoints>("points", "world points").namesFrom()
        .resource("rig", "stereo_rig", "the believed rig")
        .stateless();
  }
  explicit TriangulateDlt(const Config& c) : dlt_(c.resource<StereoRigBelief>("rig")->believedRig()) {}
  void process(Frame& f) override {
    f.out("points", triangulateEach(f.in<SensorFeatures>("features"), [&](const StereoPoint& p) { return dlt_(p.at[0], p.at[1]); }));
  }

 private:
  DltTriangulation dlt_;
};

RHECS_REGISTER_STAGE(TriangulateDlt);

}  // namespace rhecs::geometry
