// geometry.finger_file: a finger read from a finger file (the measured belief: what
// `rhecs calibrate system` writes; the format of rhecs/domain/finger_kinematics.hpp).
#include "rhecs/domain/beliefs.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::geometry {

class FingerFile : public Resource, public FingerBelief {
 public:
  static ResourceContract contract() {
    return ResourceContract("geometry.finger_file",
                            "A finger's geometry, joint offsets, base pose, limits and speeds read from a finger file "
                            "(core/include/rhecs/domain/finger_kinematics.hpp), e.g. the one `rhecs calibrate system` writes.")
        .provides("finger")
        .requiredParam<std::string>("file", "path of the finger file (YAML)");
  }
  explicit FingerFile(const Config& c) : finger_(loadFingerKinematics(c.param<std::string>("file"))) {}
  FingerKinematics believedFinger() const override { return finger_; }

 private:
  FingerKinematics finger_;
};

RHECS_REGISTER_RESOURCE(FingerFile);

}  // namespace rhecs::geometry
