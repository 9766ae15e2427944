// dynamixel.encoders: the finger's joint readings from its Dynamixel servos, read when the frame
// is grabbed (as sim.encoders: the controller needs the joints at the frame's time), or when a
// camera PC's features arrive (a pipeline split across machines).
#include "devices.hpp"

namespace rhecs::dynamixel {

class Encoders : public Stage {
 public:
  static StageContract contract() {
    return StageContract("dynamixel.encoders",
                         "Reads the finger's servos (one sync read of Present Position and Velocity) when its frame runs: "
                         "joint readings q in rad, and whether the grip holds an object. A servo that does not answer, or "
                         "reports a hardware error (overload, overheating, voltage...), fails the run, named.")
        .inputTypedBy("clock", "clock_type", "the frame clock: the servos are read when it comes (its packet is not used)")
        .param("clock_type", std::string("stereo_images"),
               "what clocks the reading: the images (when the frame is grabbed), or the features of a camera PC")
        .choices({"stereo_images", "features.pixels"})
        .output<JointState>("joints", "joint readings (rad), velocities (rad/s), and whether an object is held")
        .resource("servos", "dynamixel.finger", "the finger's servos")
        .sensesWorld();
  }
  explicit Encoders(const Config& c) : servos_(c.resource<FingerServos>("servos")) {}
  void process(Frame& f) override { f.out("joints", servos_->read()); }

 private:
  std::shared_ptr<FingerServos> servos_;
};

RHECS_REGISTER_STAGE(Encoders);

}  // namespace rhecs::dynamixel
