// vision.merge: the features of several detectors as one packet.
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::vision {

class Merge : public Stage {
 public:
  static StageContract contract() {
    return StageContract("vision.merge", "Joins up to four feature packets into one (names must differ).")
        .input<PixelFeatures>("a", "features")
        .optionalInput<PixelFeatures>("b", "more features")
        .optionalInput<PixelFeatures>("c", "more features")
        .optionalInput<PixelFeatures>("d", "more features")
        .output<PixelFeatures>("features", "all of them")
        .stateless();
  }
  explicit Merge(const Config&) {}
  void process(Frame& f) override {
    PixelFeatures out;
    for (const char* port : {"a", "b", "c", "d"})
      if (const PixelFeatures* in = f.tryIn<PixelFeatures>(port))
        for (const StereoPoint& p : in->points) {
          if (out.find(p.name)) throw std::runtime_error("two inputs both carry a feature named '" + p.name + "'");
          out.points.push_back(p);
        }
    f.out("features", std::move(out));
  }
};

RHECS_REGISTER_STAGE(Merge);

}  // namespace rhecs::vision
