// sim.pan_tilt: pan-tilt commands move the true camera heads of a sim.world.
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"
#include "world.hpp"

namespace rhecs::sim {

class PanTilt : public Stage {
 public:
  static StageContract contract() {
    return StageContract("sim.pan_tilt",
                         "Actuator: moves both camera heads towards the commanded pan and tilt, at the world's "
                         "max_head_speed_rad_s, until the next frame. The nominal rig is not told: a head that moves "
                         "changes what the pipeline must re-estimate.")
        .input<PanTiltCommand>("command", "pan and tilt targets of heads 1 and 2")
        .resource("world", "sim.world", "the world whose heads these are")
        .actsOnWorld();
  }
  explicit PanTilt(const Config& c) : world_(c.resource<SimWorld>("world")), period_s_(1.0 / c.run().rate_hz) {}
  void process(Frame& f) override { world_->movePanTilt(f.in<PanTiltCommand>("command"), f.time_s() + period_s_); }

 private:
  std::shared_ptr<SimWorld> world_;
  double period_s_;
};

RHECS_REGISTER_STAGE(PanTilt);

}  // namespace rhecs::sim
