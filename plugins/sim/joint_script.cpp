// sim.joint_script: a scripted joint trajectory, for looking at the simulator (sim_view).
#include <cmath>

#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::sim {

class JointScript : public Stage {
 public:
  static StageContract contract() {
    return StageContract("sim.joint_script",
                         "Joint position targets interpolated linearly between waypoints, one segment every segment_s; "
                         "runs once per camera frame.")
        .input<StereoImages>("images", "the frame clock (the images themselves are not used)")
        .output<JointCommand>("command", "joint position targets")
        .param("waypoints_rad", std::vector<double>{0.0, 0.6, -0.9, 0.3, 0.9, -1.4, -0.3, 0.4, -0.6, 0.0, 0.6, -0.9},
               "joint triplets (θ1, θ2, θ3), one after another")
        .unit("rad")
        .param("segment_s", 1.0, "time from one waypoint to the next").range(0.01, 1000).unit("s")
        .param("loop", true, "start again after the last waypoint");
  }
  explicit JointScript(const Config& c)
      : waypoints_(c.param<std::vector<double>>("waypoints_rad")), segment_s_(c.param<double>("segment_s")),
        loop_(c.param<bool>("loop")) {
    if (waypoints_.size() < 3 || waypoints_.size() % 3 != 0)
      throw ConfigError("waypoints_rad needs whole (θ1, θ2, θ3) triplets, got " + std::to_string(waypoints_.size()) + " numbers");
  }

  void process(Frame& f) override {
    const std::size_t n = waypoints_.size() / 3;
    double s = f.time_s() / segment_s_;
    if (loop_ && n > 1) s = std::fmod(s, static_cast<double>(n - 1));
    s = std::min(s, static_cast<double>(n - 1));
    const std::size_t i = std::min(static_cast<std::size_t>(s), n - 1), j = std::min(i + 1, n - 1);
    const double a = s - static_cast<double>(i);
    JointCommand cmd;
    cmd.mode = JointCommandMode::Position;
    for (int k = 0; k < 3; ++k) cmd.value[k] = (1 - a) * waypoints_[3 * i + k] + a * waypoints_[3 * j + k];
    f.out("command", cmd);
  }

 private:
  std::vector<double> waypoints_;
  double segment_s_;
  bool loop_;
};

RHECS_REGISTER_STAGE(JointScript);

}  // namespace rhecs::sim
