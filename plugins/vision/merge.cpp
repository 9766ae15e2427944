// vision.merge: the features of several detectors as one packet.
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::vision {

class Merge : public Stage {
 public:
  static StageContract contract() {
    return StageContract("vision.merge",
                         "Joins feature packets into one: inputs in0 … in<inputs-1>. Validation refuses two inputs that "
                         "carry a feature of the same name.")
        .param("inputs", 2, "how many feature packets to join").range(1, 16)
        .repeatedInput<PixelFeatures>("in", "inputs", "features")
        .output<PixelFeatures>("features", "all of them, in input order").namesFrom()
        .distinctNames()
        .stateless();
  }
  explicit Merge(const Config& c) {
    for (int i = 0; i < c.param<int>("inputs"); ++i) ports_.push_back("in" + std::to_string(i));
  }
  void process(Frame& f) override {
    PixelFeatures out;
    for (const std::string& port : ports_) {
      for (const StereoPoint& p : f.in<PixelFeatures>(port).points) {
        // Validation refuses clashes it can see; a detector that does not declare its names cannot be seen.
        if (out.find(p.name)) throw std::runtime_error("two inputs both carry a feature named '" + p.name + "'");
        out.points.push_back(p);
      }
    }
    f.out("features", std::move(out));
  }

 private:
  std::vector<std::string> ports_;
};

RHECS_REGISTER_STAGE(Merge);

}  // namespace rhecs::vision
