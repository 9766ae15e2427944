// sim.encoders: the finger's joint encoders, read when the frame is grabbed. A controller needs
// the joints at the frame's time; the hand reports them only after it has moved, too late for the
// frame's command (and a graph edge back from the hand would be a cycle).
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"
#include "world.hpp"

namespace rhecs::sim {

class Encoders : public Stage {
 public:
  static StageContract contract() {
    return StageContract("sim.encoders", "Reads the simulated finger's joint encoders (with their noise) when its frame runs: at the frame's "
                         "time with max_in_flight: 1, as the control pipelines run.")
        .input<StereoImages>("images", "the frame clock: read when the frame is grabbed (the images are not used)")
        .output<JointState>("joints", "measured joint readings, and whether an object is held")
        .resource("world", "sim.world", "the world whose finger this is")
        .sensesWorld();
  }
  explicit Encoders(const Config& c) : world_(c.resource<SimWorld>("world")) {}
  void process(Frame& f) override { f.out("joints", world_->measuredJoints()); }

 private:
  std::shared_ptr<SimWorld> world_;
};

RHECS_REGISTER_STAGE(Encoders);

}  // namespace rhecs::sim
