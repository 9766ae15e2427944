// sim.hand: the simulated finger. Each frame it takes a joint command and runs the 140 Hz
// joint loop of the sim.world up to the next frame's time.
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"
#include "world.hpp"

namespace rhecs::sim {

class Hand : public Stage {
 public:
  static StageContract contract() {
    return StageContract("sim.hand",
                         "Actuator: joint targets, or velocities for one frame (the joints move by at most q̇ · period, then "
                         "hold), executed by the world's joint loop (limits, speed limits, backlash, encoder noise); grasp "
                         "attaches a box within reach. Safe stop holds position.")
        .input<JointCommand>("command", "position targets (rad) or velocities (rad/s), and grasp/release")
        .output<JointState>("joints", "the measured joint state after the loop has run to the next frame")
        .output<TrueJointState>("true_joints", "the true joint state then (ground truth, for evaluation stages)")
        .resource("world", "sim.world", "the world whose finger this is")
        .actsOnWorld();
  }
  explicit Hand(const Config& c) : world_(c.resource<SimWorld>("world")), period_s_(1.0 / c.run().rate_hz) {}

  void process(Frame& f) override {
    // The command of frame k acts until frame k+1 is grabbed.
    f.out("joints", world_->drive(f.in<JointCommand>("command"), f.time_s() + period_s_, period_s_));
    f.out("true_joints", world_->trueJoints());
  }
  void safeStop() noexcept override { world_->safeStop(); }
  /// Checked at every 140 Hz step: how often the loop had to hold a command back.
  Metrics summary() const override {
    const SimWorld::LoopCounts n = world_->loopCounts();
    return {{"loop_steps", static_cast<double>(n.steps)},
            {"speed_limited_steps", static_cast<double>(n.speed_limited)},
            {"position_limited_steps", static_cast<double>(n.position_limited)}};
  }

 private:
  std::shared_ptr<SimWorld> world_;
  double period_s_;
};

RHECS_REGISTER_STAGE(Hand);

}  // namespace rhecs::sim
