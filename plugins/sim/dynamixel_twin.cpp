// sim.dynamixel_twin: the world's finger, grip and camera heads served as Dynamixel X series
// servos (Protocol 2.0) on a pseudo-terminal, so that a second process drives the simulated rig
// through the same bytes, port and stages (dynamixel.*) as a real one. The servos move by the
// world's own joint loop, as sim.hand moves them; faults can be injected to test what a rig does
// when a servo stops answering, its answers are corrupted or it reports a hardware error.
#include <atomic>
#include <cmath>
#include <map>
#include <mutex>

#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"
#include "chain_server.hpp"
#include "servo_chain.hpp"
#include "world.hpp"

namespace rhecs::sim {

using namespace rhecs::dynamixel;

namespace {
/// A write or sync write that touches a Goal Position byte.
bool writesGoals(const dynamixel::Packet& p) {
  const auto i = static_cast<Instruction>(p.instruction);
  if (p.params.size() < 4 || (i != Instruction::Write && i != Instruction::SyncWrite)) return false;
  const std::uint32_t from = getLE(p.params.data(), 2);
  const std::uint32_t n = i == Instruction::Write ? static_cast<std::uint32_t>(p.params.size() - 2) : getLE(p.params.data() + 2, 2);
  return from < reg::goal_position.address + reg::goal_position.size && reg::goal_position.address < from + n;
}

/// The heads' servos: zero at 2048, turning with the head.
constexpr JointMapping kHeadMapping{2048, 1};
std::int32_t headTicks(double rad) { return kHeadMapping.toTicks(rad); }
double headRad(std::uint32_t ticks) { return kHeadMapping.toRad(static_cast<std::int32_t>(ticks)); }

/// A read or sync read whose data hold Present Position: the ids it asked (none otherwise).
std::vector<std::uint8_t> readsPresentPosition(const dynamixel::Packet& p) {
  const auto i = static_cast<Instruction>(p.instruction);
  if (p.params.size() < 4 || (i != Instruction::Read && i != Instruction::SyncRead)) return {};
  const std::uint32_t from = getLE(p.params.data(), 2), n = getLE(p.params.data() + 2, 2);
  if (from > reg::present_position.address || from + n < reg::present_position.address + reg::present_position.size) return {};
  if (i == Instruction::Read) return {p.id};
  return std::vector<std::uint8_t>(p.params.begin() + 4, p.params.end());
}

/// What the twin checks of one group of goals the rig wrote (the finger's, the heads'): within
/// the limits, no step faster than the speed limit, a hold always allowed.
struct GoalCheck {
  /// `reported`: each servo's position as the chain last answered it in a read (NaN: never).
  void check(const Eigen::VectorXd& goal, const Eigen::VectorXd& present, const Eigen::VectorXd& reported, const Eigen::VectorXd& min,
             const Eigen::VectorXd& max, const Eigen::VectorXd& max_speed, double now_s, double period_s);
  std::uint64_t outside_limits = 0, over_speed = 0;
  double max_speed_seen = 0;
  Eigen::VectorXd last;
  double last_s = 0;
  bool have = false;
};

/// The X series' default Moving Threshold: 10 velocity units (0.229 rpm each).
constexpr double kMovingThresholdRadS = 10 * kRadPerSecondPerVelocityUnit;

std::vector<std::uint8_t> idsOf(const std::vector<double>& v) {
  std::vector<std::uint8_t> ids;
  for (double x : v) {
    if (x != std::floor(x)) throw ConfigError("a servo id is a whole number 0..252, not " + std::to_string(x));
    ids.push_back(static_cast<std::uint8_t>(x));
  }
  return ids;
}

/// Every servo of the twin: the joints', the grip's, the heads'; an id given twice is refused.
std::vector<std::uint8_t> allIds(const Config& c) {
  std::vector<std::uint8_t> all = idsOf(c.param<std::vector<double>>("ids"));
  if (c.param<int>("grip_id") >= 0) all.push_back(static_cast<std::uint8_t>(c.param<int>("grip_id")));
  for (std::uint8_t id : idsOf(c.param<std::vector<double>>("head_ids"))) all.push_back(id);
  for (std::size_t i = 0; i < all.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (all[i] == all[j]) throw ConfigError("servo id " + std::to_string(all[i]) + " is given twice (ids, grip_id, head_ids)");
  return all;
}
}  // namespace

class DynamixelTwin : public Stage {
 public:
  static StageContract contract();
  explicit DynamixelTwin(const Config& c);
  /// The server's thread first: it reaches into the members below it.
  ~DynamixelTwin() override { server_.reset(); }
  void process(Frame& f) override;
  Metrics summary() const override;

 private:
  struct Goals {
    Eigen::Vector3d joints_rad, speed_rad_s;
    bool torque[3] = {false, false, false};  // each servo's own: one that shut down goes limp alone
    double grip_ticks = 0;
    bool grip_torque = false;
    PanTiltCommand heads;
  };
  Goals readGoals();                   // from the chain's tables, under the lock
  void publishPresent(double period_s);  // the world's state into the chain's tables
  JointCommand stepGrip(const Goals& g, double period_s);
  /// Every goal the rig writes is checked against the true limits, and against the speed limit
  /// over one frame period from the goal before (requires the lock).
  void checkGoals();
  void injectFault();
  int torqueOn() const {  // of the joints' servos (requires the lock)
    int n = 0;
    for (std::uint8_t id : joint_ids_) n += chain_.get(id, reg::torque_enable) != 0;
    return n;
  }
  double sinceStart() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count() - start_s_;
  }
  void heard(const dynamixel::Packet& p);  // the server's thread, after each instruction (locked)
  /// Each servo's position as the chain last answered it in a read, in radians (NaN: never).
  double reportedRad(std::uint8_t id, const JointMapping& m) const {
    const auto it = reported_ticks_.find(id);
    return it == reported_ticks_.end() ? NAN : m.toRad(static_cast<std::int32_t>(it->second));
  }

  std::shared_ptr<SimWorld> world_;
  Logger log_;
  std::vector<std::uint8_t> joint_ids_, head_ids_;
  int grip_id_;
  JointMapping mapping_[3];
  double grip_open_, grip_closed_, grip_contact_, grip_speed_rad_s_, grip_ticks_;
  std::string fault_;
  int fault_servo_;
  double fault_after_s_, end_after_idle_s_;
  std::uint8_t fault_bits_;
  double period_s_;
  bool fault_done_ = false;
  Eigen::Vector3d setpoint_rad_;

  mutable std::mutex mutex_;  // the chain: the pty thread answers, process() moves
  ServoChain chain_;
  std::atomic<double> first_instruction_s_{-1}, last_instruction_s_{-1};
  std::map<std::uint8_t, std::uint32_t> reported_ticks_;  // Present Position as last answered (under the lock)
  std::unique_ptr<ChainServer> server_;  // reset first by the destructor: its thread uses the rest
  double start_s_ = 0;

  // What the rig sent, checked against the true finger's limits and the heads'.
  GoalCheck finger_check_, head_check_;
  double motion_after_quiet_rad_ = 0;  // how far a joint moved after the rig's last instruction
  Eigen::Vector3d joints_at_last_instruction_ = Eigen::Vector3d::Zero();
  JointLimits true_limits_;
};

StageContract DynamixelTwin::contract() {
  return StageContract("sim.dynamixel_twin",
                       "The world's finger (ids), grip (grip_id) and heads (head_ids) as X series servos on a "
                       "pseudo-terminal linked at `link`: ping, read, write, sync read and sync write as a real chain "
                       "answers them. Each frame the goals written so far move the world's joint loop to the next "
                       "frame's time (within the true limits, at most the profile velocity); the present position, "
                       "velocity and moving flags are the world's (encoder noise included). A grip closing on the "
                       "box stops at grip_contact_ticks and holds it. Faults: a servo that goes silent, answers with "
                       "bad CRCs (once or for good), or reports a hardware error, from fault_after_s after the rig's first instruction.")
      .input<StereoImages>("images", "the frame clock (the images are not used)")
      .output<TrueJointState>("true_joints", "the true joint state after the frame's motion")
      .resource("world", "sim.world", "the world whose finger and heads are served")
      .actsOnWorld()
      .requiredParam<std::string>("link", "path of the symlink to the pseudo-terminal (what the rig's dynamixel.bus opens)")
      .param("ids", std::vector<double>{1, 2, 3}, "servo ids of joints θ1, θ2, θ3").size(3).range(0, 252)
      .param("zero_ticks", std::vector<double>{2048, 2048, 2048}, "each servo's position at joint reading 0").size(3)
      .range(0, 4095).unit("tick")
      .param("direction", std::vector<double>{1, 1, 1}, "+1 or -1: how each servo is mounted").size(3).range(-1, 1)
      .param("grip_id", 4, "servo id of the grip (-1: none)").range(-1, 252)
      .param("grip_open_ticks", 2048, "grip position when open").range(0, 4095).unit("tick")
      .param("grip_closed_ticks", 2560, "grip position when closed on nothing").range(0, 4095).unit("tick")
      .param("grip_contact_ticks", 2300, "where the closing grip meets the box (between open and closed)").range(0, 4095).unit("tick")
      .param("grip_speed_rad_s", 6.0, "the grip's top speed").range(0.1, 50).unit("rad/s")
      .param("head_ids", std::vector<double>{5, 6, 7, 8}, "servo ids of pan 1, tilt 1, pan 2, tilt 2 (empty: no heads)")
      .sizeOrEmpty(4).range(0, 252)
      .param("model_number", 1020, "what the servos answer a ping with (1020: XM430-W350)").range(0, 65535)
      .param("end_after_idle_s", 2.0, "once a rig has spoken, the run ends when it has been silent this long (0: never)")
      .range(0, 3600).unit("s")
      .param("fault", std::string("none"), "a fault from fault_after_s on: silent (a servo answers and obeys nothing), "
                                           "corrupt (every answer's CRC wrong), corrupt_once (one answer), hardware_error")
      .choices({"none", "silent", "corrupt", "corrupt_once", "hardware_error"})
      .param("fault_servo", 2, "the faulty servo's id").range(0, 252)
      .param("fault_after_s", 1.0, "when the fault begins: this long after the rig's first instruction").range(0, 1e6).unit("s")
      .param("fault_bits", 32, "hardware_error: the Hardware Error Status bits (32: overload, 4: overheating, 1: voltage)")
      .range(1, 255)
;
}

DynamixelTwin::DynamixelTwin(const Config& c)
    : world_(c.resource<SimWorld>("world")), log_(c.log()),
      joint_ids_(idsOf(c.param<std::vector<double>>("ids"))), head_ids_(idsOf(c.param<std::vector<double>>("head_ids"))),
      grip_id_(c.param<int>("grip_id")), grip_open_(c.param<int>("grip_open_ticks")), grip_closed_(c.param<int>("grip_closed_ticks")),
      grip_contact_(c.param<int>("grip_contact_ticks")), grip_speed_rad_s_(c.param<double>("grip_speed_rad_s")),
      grip_ticks_(grip_open_), fault_(c.param<std::string>("fault")), fault_servo_(c.param<int>("fault_servo")),
      fault_after_s_(c.param<double>("fault_after_s")), end_after_idle_s_(c.param<double>("end_after_idle_s")),
      fault_bits_(static_cast<std::uint8_t>(c.param<int>("fault_bits"))),
      period_s_(1.0 / c.run().rate_hz),
      chain_(allIds(c), static_cast<std::uint16_t>(c.param<int>("model_number"))) {
  const auto zero = c.param<std::vector<double>>("zero_ticks"), dir = c.param<std::vector<double>>("direction");
  for (int i = 0; i < 3; ++i) {
    if (dir[i] != 1 && dir[i] != -1) throw ConfigError("direction: each is +1 or -1");
    mapping_[i] = {static_cast<std::int32_t>(zero[i]), static_cast<int>(dir[i])};
  }
  if ((grip_contact_ - grip_open_) * (grip_closed_ - grip_contact_) <= 0)
    throw ConfigError("grip_contact_ticks must lie between grip_open_ticks and grip_closed_ticks");
  setpoint_rad_ = world_->trueJoints().position_rad;
  true_limits_ = world_->snapshot().finger.limits();
  for (int i = 0; i < 3; ++i) chain_.set(joint_ids_[i], reg::goal_position, static_cast<std::uint32_t>(mapping_[i].toTicks(setpoint_rad_[i])));
  if (grip_id_ >= 0) chain_.set(static_cast<std::uint8_t>(grip_id_), reg::goal_position, static_cast<std::uint32_t>(grip_open_));
  if (!head_ids_.empty()) {
    const PanTiltCommand heads = world_->headAngles();
    for (int h = 0; h < 2; ++h) {
      chain_.set(head_ids_[2 * h], reg::goal_position, static_cast<std::uint32_t>(headTicks(heads.pan_rad[h])));
      chain_.set(head_ids_[2 * h + 1], reg::goal_position, static_cast<std::uint32_t>(headTicks(heads.tilt_rad[h])));
    }
  }
  publishPresent(1.0 / c.run().rate_hz);
  start_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  try {
    server_ = std::make_unique<ChainServer>(chain_, mutex_, c.param<std::string>("link"),
                                            [this](const dynamixel::Packet& p) { heard(p); });
  } catch (const LinkError& e) {
    throw ConfigError(e.what());
  }
 log_.info("serving " + std::to_string(joint_ids_.size() + (grip_id_ >= 0 ? 1 : 0) + head_ids_.size()) +
            " servos on " + c.param<std::string>("link") + " -> " + server_->slavePath());
}

void DynamixelTwin::heard(const dynamixel::Packet& p) {
  last_instruction_s_ = sinceStart();
  joints_at_last_instruction_ = world_->trueJoints().position_rad;
  if (first_instruction_s_ < 0) first_instruction_s_ = last_instruction_s_.load();
  // Under the lock the chain answered with: its table is what the answer carried. A silent servo
  // reported nothing.
  for (std::uint8_t id : readsPresentPosition(p))
    if (chain_.has(id) && !chain_.fault(id).silent) reported_ticks_[id] = chain_.get(id, reg::present_position);
  if (writesGoals(p)) checkGoals();
}

DynamixelTwin::Goals DynamixelTwin::readGoals() {
  std::lock_guard lock(mutex_);
  Goals g;
  for (int i = 0; i < 3; ++i) {
    g.joints_rad[i] = mapping_[i].toRad(static_cast<std::int32_t>(chain_.get(joint_ids_[i], reg::goal_position)));
    const std::uint32_t profile = chain_.get(joint_ids_[i], reg::profile_velocity);
    g.speed_rad_s[i] = profile == 0 ? INFINITY : profile * kRadPerSecondPerVelocityUnit;
    g.torque[i] = chain_.get(joint_ids_[i], reg::torque_enable) != 0;
  }
  if (grip_id_ >= 0) {
    const auto id = static_cast<std::uint8_t>(grip_id_);
    g.grip_ticks = static_cast<std::int32_t>(chain_.get(id, reg::goal_position));
    g.grip_torque = chain_.get(id, reg::torque_enable) != 0;
  }
  if (!head_ids_.empty())
    for (int h = 0; h < 2; ++h) {
      g.heads.pan_rad[h] = headRad(chain_.get(head_ids_[2 * h], reg::goal_position));
      g.heads.tilt_rad[h] = headRad(chain_.get(head_ids_[2 * h + 1], reg::goal_position));
    }
  return g;
}

/// The grip moves towards its goal at its speed. Closing past the contact point with the box in
/// reach, it grasps and stops there; opening past it, it lets go.
JointCommand DynamixelTwin::stepGrip(const Goals& g, double period_s) {
  JointCommand cmd;
  if (grip_id_ < 0 || !g.grip_torque) return cmd;
  const double step = grip_speed_rad_s_ * period_s / kRadPerTick, closing = grip_closed_ > grip_open_ ? 1 : -1;
  const double before = grip_ticks_;
  grip_ticks_ += std::clamp(g.grip_ticks - grip_ticks_, -step, step);
  const bool held = world_->trueJoints().grasping;
  const double past_before = (before - grip_contact_) * closing, past_now = (grip_ticks_ - grip_contact_) * closing;
  if (!held && past_before < 0 && past_now >= 0) {
    cmd.grip = GripAction::Grasp;  // the jaws meet the box, if it is there
    grip_ticks_ = grip_contact_;
  } else if (held && past_now > 0) {
    grip_ticks_ = grip_contact_;  // the box is between the jaws
  } else if (held && past_now < 0) {
    cmd.grip = GripAction::Release;
  }
  return cmd;
}

void GoalCheck::check(const Eigen::VectorXd& goal, const Eigen::VectorXd& present, const Eigen::VectorXd& reported,
                      const Eigen::VectorXd& min, const Eigen::VectorXd& max, const Eigen::VectorXd& max_speed, double now_s,
                      double period_s) {
  if (((goal - min).array() < -1e-9).any() || ((goal - max).array() > 1e-9).any()) ++outside_limits;
  if (have && goal == last) return;  // unchanged: a write to another group's servos
  // A hold (goal = where the joint stands) is always allowed: it is how a rig stops. A rig
  // knows where a joint stands only from a read (ServoGroup::hold: a sync read, then its
  // positions as the goals), and a moving joint goes on moving while the answer travels and the
  // goals come back: judged against the position when the write arrives, a hold of heads
  // sweeping at full speed on a loaded machine was counted as a step too fast. So a goal within
  // 2 ticks of the position the chain last answered for that servo is a hold as well. Not a
  // wider tolerance around the present position (max speed × the time since the read would
  // also let through goals where the joint never stood): such a goal is a place the joint truly
  // stood, within its limits, and the servo's profile velocity takes it back there. Every other
  // goal is checked as before: within the limits, and max speed × the time since the goals before.
  const bool hold = ((goal - present).cwiseAbs().array() <= 2 * kRadPerTick ||
                     (goal - reported).cwiseAbs().array() <= 2 * kRadPerTick).all();
  if (have && !hold) {
    // The time the step took: since these goals last changed, but at least a frame period (two
    // commands close together are a late one and a punctual one, not a joint going twice as fast).
    const double dt = std::max(period_s, now_s - last_s);
    const Eigen::VectorXd speed = (goal - last).cwiseAbs() / dt;
    max_speed_seen = std::max(max_speed_seen, speed.maxCoeff());
    // A tick of rounding either way, and 5 % for the time the bytes took to get here varying.
    if (((speed - 1.05 * max_speed).array() > 2 * kRadPerTick / dt).any()) ++over_speed;
  }
  last = goal, last_s = now_s, have = true;
}

void DynamixelTwin::checkGoals() {
  const double now = sinceStart();
  Eigen::VectorXd goal(3), present(3), reported(3);
  for (int i = 0; i < 3; ++i) {
    goal[i] = mapping_[i].toRad(static_cast<std::int32_t>(chain_.get(joint_ids_[i], reg::goal_position)));
    present[i] = mapping_[i].toRad(static_cast<std::int32_t>(chain_.get(joint_ids_[i], reg::present_position)));
    reported[i] = reportedRad(joint_ids_[i], mapping_[i]);
  }
  finger_check_.check(goal, present, reported, true_limits_.min_rad, true_limits_.max_rad, true_limits_.max_speed_rad_s, now,
                      period_s_);
  if (head_ids_.empty()) return;
  // The heads: pan within ±1.5 rad, tilt within ±1.0 rad, at the world's head speed.
  Eigen::VectorXd heads(4), present_heads(4), reported_heads(4), limit(4);
  for (int i = 0; i < 4; ++i) {
    heads[i] = headRad(chain_.get(head_ids_[i], reg::goal_position));
    present_heads[i] = headRad(chain_.get(head_ids_[i], reg::present_position));
    reported_heads[i] = reportedRad(head_ids_[i], kHeadMapping);
    limit[i] = i % 2 == 0 ? 1.5 : 1.0;
  }
  head_check_.check(heads, present_heads, reported_heads, -limit, limit, Eigen::VectorXd::Constant(4, world_->maxHeadSpeed()), now, period_s_);
}

void DynamixelTwin::publishPresent(double) {
  const JointState measured = world_->measuredJoints();
  const PanTiltCommand heads = world_->headAngles();
  std::lock_guard lock(mutex_);
  for (int i = 0; i < 3; ++i) {
    const double v = measured.velocity_rad_s[i];
    chain_.set(joint_ids_[i], reg::present_position, static_cast<std::uint32_t>(mapping_[i].toTicks(measured.position_rad[i])));
    chain_.set(joint_ids_[i], reg::present_velocity,
               static_cast<std::uint32_t>(static_cast<std::int32_t>(std::lround(mapping_[i].direction * v / kRadPerSecondPerVelocityUnit))));
    chain_.set(joint_ids_[i], reg::moving, std::abs(v) > kMovingThresholdRadS);
  }
  if (grip_id_ >= 0) {
    const auto id = static_cast<std::uint8_t>(grip_id_);
    const auto now = static_cast<std::int32_t>(std::lround(grip_ticks_));
    chain_.set(id, reg::moving, now != static_cast<std::int32_t>(chain_.get(id, reg::present_position)));
    chain_.set(id, reg::present_position, static_cast<std::uint32_t>(now));
  }
  if (!head_ids_.empty())
    for (int h = 0; h < 2; ++h) {
      chain_.set(head_ids_[2 * h], reg::present_position, static_cast<std::uint32_t>(headTicks(heads.pan_rad[h])));
      chain_.set(head_ids_[2 * h + 1], reg::present_position, static_cast<std::uint32_t>(headTicks(heads.tilt_rad[h])));
    }
}

void DynamixelTwin::injectFault() {
  const double first = first_instruction_s_;
  if (fault_ == "none" || fault_done_ || first < 0 || sinceStart() - first < fault_after_s_) return;
  fault_done_ = true;
  const auto id = static_cast<std::uint8_t>(fault_servo_);
  std::lock_guard lock(mutex_);
  if (!chain_.has(id)) throw std::runtime_error("fault_servo " + std::to_string(fault_servo_) + " is not a servo of the twin");
  if (fault_ == "silent") chain_.fault(id).silent = true;
  if (fault_ == "corrupt") chain_.fault(id).corrupt_replies = -1;
  if (fault_ == "corrupt_once") chain_.fault(id).corrupt_replies = 1;
  if (fault_ == "hardware_error") chain_.set(id, reg::hardware_error_status, fault_bits_);
  log_.warn("fault injected: servo " + std::to_string(fault_servo_) + " " + fault_);
}

void DynamixelTwin::process(Frame& f) {
  injectFault();
  const Goals g = readGoals();
  JointCommand cmd = stepGrip(g, period_s_);
  cmd.mode = JointCommandMode::Position;
  // The servo's profile: the setpoint moves towards the goal at most at the profile velocity.
  // Torque off: the joint stays where it is (the twin has no gravity).
  const Eigen::Vector3d now_rad = world_->trueJoints().position_rad;
  for (int i = 0; i < 3; ++i) {
    const double step = g.speed_rad_s[i] * period_s_;
    setpoint_rad_[i] = g.torque[i] ? setpoint_rad_[i] + std::clamp(g.joints_rad[i] - setpoint_rad_[i], -step, step) : now_rad[i];
  }
  cmd.value = setpoint_rad_;
  world_->drive(cmd, f.time_s() + period_s_, period_s_);
  if (!head_ids_.empty()) world_->movePanTilt(g.heads, f.time_s() + period_s_);
  publishPresent(period_s_);
  f.out("true_joints", world_->trueJoints());
  const double last = last_instruction_s_;
  const double now = sinceStart();
  if (last >= 0 && now - last > 0.5) {  // the rig has gone quiet: does the finger hold?
    std::lock_guard lock(mutex_);
    motion_after_quiet_rad_ = std::max(motion_after_quiet_rad_,
                                       (world_->trueJoints().position_rad - joints_at_last_instruction_).cwiseAbs().maxCoeff());
  }
  if (end_after_idle_s_ > 0 && last >= 0 && now - last > end_after_idle_s_) {
    f.log().info("the rig has been silent for " + formatted("%.1f", now - last) + " s: the twin ends");
    f.endOfStream();
  }
}

Metrics DynamixelTwin::summary() const {
  std::lock_guard lock(mutex_);
  Metrics m{{"instructions", static_cast<double>(server_->instructions())},
            {"crc_errors", static_cast<double>(server_->crcErrors())},
            {"goals_outside_limits", static_cast<double>(finger_check_.outside_limits)},
            {"goal_steps_over_speed", static_cast<double>(finger_check_.over_speed)},
            {"max_goal_speed_rad_s", finger_check_.max_speed_seen},
            {"motion_after_rig_went_quiet_rad", motion_after_quiet_rad_},
            {"finger_servos_with_torque_on", static_cast<double>(torqueOn())},
            {"head_goals_outside_limits", static_cast<double>(head_check_.outside_limits)},
            {"head_goal_steps_over_speed", static_cast<double>(head_check_.over_speed)}};
  return m;
}

RHECS_REGISTER_STAGE(DynamixelTwin);

}  // namespace rhecs::sim
