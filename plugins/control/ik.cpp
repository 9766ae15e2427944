// control.ik: a Cartesian target → joint targets through the believed finger's inverse
// kinematics (SPEC §1, the corrected closed form). An unreachable target is reported and never
// commanded: the finger holds where it is.
#include <cstdio>

#include "rhecs/domain/beliefs.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::control {

class Ik : public Stage {
 public:
  static StageContract contract() {
    return StageContract("control.ik",
                         "Joint position targets for a named 3-D point, by the believed finger's IK: the elbow asked for, or "
                         "the solution within joint limits nearest the current joints. Unreachable or unseen: hold.")
        .input<WorldPoints>("points", "3-D points (e.g. geometry.triangulate_midpoint)")
        .input<JointState>("joints", "measured joint readings at the frame")
        .output<JointCommand>("command", "joint position targets (the current joints when holding)")
        .resource("finger", "finger", "the believed finger")
        .param("point", std::string("object_marker"), "the point's name")
        .param("elbow", std::string("nearest"), "which IK solution").choices({"nearest", "up", "down"});
  }
  explicit Ik(const Config& c)
      : finger_(c.resource<FingerBelief>("finger")->believedFinger()), point_(c.param<std::string>("point")) {
    const std::string e = c.param<std::string>("elbow");
    if (e != "nearest") elbow_ = e == "up" ? Elbow::Up : Elbow::Down;
  }

  void process(Frame& f) override {
    const JointState& joints = f.in<JointState>("joints");
    JointCommand command;
    command.mode = JointCommandMode::Position;
    command.value = joints.position_rad;  // hold, unless there is a reachable target
    const WorldPoint* p = f.in<WorldPoints>("points").find(point_);
    std::string why;
    if (!p || !p->valid) {
      why = "the point '" + point_ + "' is not seen";
    } else {
      const IkSolution s = finger_.inverseNearest(p->position_m, joints.position_rad, elbow_);
      if (s.ok()) command.value = *s.joints_rad, ++commanded_;
      else why = "unreachable: " + s.reason;
    }
    if (!why.empty()) ++held_;
    if (why != last_reason_ && !why.empty())
      f.log().warn("holding: " + why);
    last_reason_ = why;
    f.out("command", command);
  }

  Metrics summary() const override {
    return {{"frames_commanded", static_cast<double>(commanded_)}, {"frames_held", static_cast<double>(held_)}};
  }

 private:
  FingerKinematics finger_;
  std::string point_;
  std::optional<Elbow> elbow_;
  std::string last_reason_;
  std::uint64_t commanded_ = 0, held_ = 0;
};

RHECS_REGISTER_STAGE(Ik);

}  // namespace rhecs::control
