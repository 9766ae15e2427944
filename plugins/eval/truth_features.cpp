// eval.truth_features: the true pixel positions as if detected — an oracle detector, to measure
// the geometry chain alone, or as the ideal against which a detector is compared.
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::eval {

class TruthFeatures : public Stage {
 public:
  static StageContract contract() {
    return StageContract("eval.truth_features",
                         "Oracle detector (evaluation only): the named features at their true distorted pixels, "
                         "valid where the simulator says they are visible.")
        .input<GroundTruth>("truth", "the simulator's ground truth")
        .output<PixelFeatures>("features", "the true pixels of the features present in the truth")
        .stateless()
        .evaluation();
  }
  explicit TruthFeatures(const Config&) {}
  void process(Frame& f) override {
    const GroundTruth& truth = f.in<GroundTruth>("truth");
    PixelFeatures out;
    for (const FeatureTruth& t : truth.features) {
      StereoPoint p;
      p.name = t.name;
      for (int i = 0; i < 2; ++i) p.at[i] = t.pixel[i], p.valid[i] = t.visible[i];
      out.points.push_back(std::move(p));
    }
    f.out("features", std::move(out));
  }
};

RHECS_REGISTER_STAGE(TruthFeatures);

}  // namespace rhecs::eval
