// Issue 15: the pick-and-place in two processes, the twin (pipelines/twin_rig.yaml: the world,
// its camera stream, its servos on a pty) and the rig (pipelines/rig_pick_place.yaml: only
// real-device stages), over the real protocols. The truth is the twin's: where the box came to
// rest, every goal the rig wrote against the true finger's limits, and whether the finger held
// once the rig had stopped. Faults are the twin's: a servo that goes silent, corrupted answers,
// a hardware error, the camera stream stopping; and the rig's own Ctrl-C and SIGTERM.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <csignal>
#include <fstream>
#include <regex>
#include <thread>

#include "scratch.hpp"
#include "serial_port.hpp"
#include "servo_bus.hpp"

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using rhecs::test::slurp;

namespace {

const std::string kPipelines = std::string(RHECS_SOURCE_DIR) + "/pipelines/";

/// A stage's summary figure from `rhecs run --stats` JSON (NaN if absent).
double figure(const nlohmann::json& stats, const std::string& stage, const std::string& key) {
  for (const auto& s : stats["stages"])
    if (s["name"] == stage && s["summary"].contains(key) && s["summary"][key].is_number()) return s["summary"][key].get<double>();
  return NAN;
}

std::string lastLine(const std::string& text) {
  std::string t = text;
  while (!t.empty() && t.back() == '\n') t.pop_back();
  return t.substr(t.rfind('\n') + 1);
}

class TwinRig : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = rhecs::test::scratchDir("twin_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
  }
  /// Starts the twin; true once it serves its servos and publishes its stream (port learnt).
  bool startTwin(const std::vector<std::string>& sets = {}) {
    std::vector<std::string> args = {"run", kPipelines + "twin_rig.yaml", "--stats", (dir_ / "twin.json").string(),
                                     "--set", "resources.world.params.write_belief_rig=" + (dir_ / "rig.yaml").string(),
                                     "--set", "resources.world.params.write_belief_finger=" + (dir_ / "finger.yaml").string(),
                                     "--set", "stages.servos.params.link=" + (dir_ / "servos").string(),
                                     "--set", "stages.stream.params.port=0"};
    for (const std::string& s : sets) args.insert(args.end(), {"--set", s});
    twin_ = std::make_unique<rhecs::test::ToolProcess>(dir_, args, "twin");
    if (!twin_->waitForLog("serving", 20s) || !twin_->waitForLog("publishing on tcp://", 20s)) return false;
    std::smatch m;
    const std::string log = twin_->err();
    if (!std::regex_search(log, m, std::regex("publishing on tcp://127\\.0\\.0\\.1:([0-9]+)"))) return false;
    port_ = m[1];
    return true;
  }
  /// The rig's pipeline against the twin: its calibration files, its servos and (when it has
  /// them: not the split control PC) its cameras.
  rhecs::test::ToolResult runRig(const std::string& pipeline = "rig_pick_place.yaml", const std::vector<std::string>& sets = {}) {
    std::vector<std::string> args = {"run", kPipelines + pipeline, "--stats", (dir_ / "rig.json").string(),
                                     "--set", "resources.rig.params.file=" + (dir_ / "rig.yaml").string(),
                                     "--set", "resources.finger.params.file=" + (dir_ / "finger.yaml").string(),
                                     "--set", "resources.bus.params.port=" + (dir_ / "servos").string()};
    if (pipeline != "split_control_pc.yaml") args.insert(args.end(), {"--set", "stages.cameras.params.left=tcp://127.0.0.1:" + port_});
    for (const std::string& s : sets) args.insert(args.end(), {"--set", s});
    return rhecs::test::runTool(dir_, args);
  }
  /// The twin's stats once it has ended by itself (the rig silent for 2 s).
  nlohmann::json twinStats() {
    const std::optional<int> code = twin_->wait(20s);
    EXPECT_TRUE(code) << "the twin did not end";
    if (!code) return {};
    EXPECT_EQ(*code, 0) << twin_->err();
    return nlohmann::json::parse(slurp(dir_ / "twin.json"), nullptr, false);
  }
  nlohmann::json rigStats() { return nlohmann::json::parse(slurp(dir_ / "rig.json"), nullptr, false); }
  /// What holds in every run, whatever happened: the rig never wrote a goal outside the true
  /// limits or faster than the speed limits, and once it went quiet the finger held.
  void expectSafe(const nlohmann::json& twin, double hold_within_rad) {
    EXPECT_EQ(figure(twin, "servos", "goals_outside_limits"), 0);
    EXPECT_EQ(figure(twin, "servos", "goal_steps_over_speed"), 0);
    EXPECT_LE(figure(twin, "servos", "max_goal_speed_rad_s"), 3.0 + 0.2);
    EXPECT_LE(figure(twin, "servos", "motion_after_rig_went_quiet_rad"), hold_within_rad);
  }

  fs::path dir_;
  std::string port_;
  std::unique_ptr<rhecs::test::ToolProcess> twin_;
};

TEST_F(TwinRig, ThePickAndPlaceInTwoProcessesOverTheRealProtocols) {
  ASSERT_TRUE(startTwin()) << twin_->err();
  const rhecs::test::ToolResult rig = runRig();
  EXPECT_EQ(rig.exit_code, 0) << rig.err;
  const nlohmann::json twin = twinStats();
  // The box, by the twin's truth: grasped, let go, on the pad where the task was told to put it.
  EXPECT_EQ(figure(twin, "errors", "grasped"), 1);
  EXPECT_EQ(figure(twin, "errors", "released"), 1);
  EXPECT_LT(figure(twin, "errors", "object_on_pad_error_mm"), 3.0);
  EXPECT_LT(figure(twin, "errors", "tip_to_marker_at_grasp_mm"), 3.0);
  expectSafe(twin, 4 * 0.00154);  // held at the end: a few ticks of settling
  const nlohmann::json r = rigStats();
  EXPECT_EQ(figure(r, "task", "success"), 1);
  // Clean answers: no CRC error. On a loaded machine an answer can come after the bus's 20 ms
  // timeout; that try is retried like any failed one, and there are few of them.
  EXPECT_EQ(figure(r, "hand", "bus_crc_errors"), 0);
  EXPECT_EQ(figure(r, "hand", "bus_retries"), figure(r, "hand", "bus_timeouts"));
  EXPECT_LE(figure(r, "hand", "bus_timeouts"), 3);
}

// Issue 18: the same pick-and-place split across two more processes as across two PCs: the
// camera PC (cameras and detectors) publishes the features over ZeroMQ with CURVE, as across
// machines (its keys, the control PC's key let in, every address bound); the control PC (the
// task, the controller, the servos) subscribes. The same success and the same bounds on the
// twin's truth as the one-process rig above.
TEST_F(TwinRig, ThePickAndPlaceSplitAcrossACameraPCAndAControlPCOverZeroMQWithCurve) {
  for (const char* who : {"camera_pc", "control_pc"})
    ASSERT_EQ(rhecs::test::runTool(dir_, {"keys", "create", (dir_ / who).string()}).exit_code, 0);
  fs::create_directories(dir_ / "allowed");
  fs::copy_file(dir_ / "control_pc.key", dir_ / "allowed/control_pc.key");
  ASSERT_TRUE(startTwin()) << twin_->err();
  const std::string link = std::to_string(rhecs::test::freePort());
  rhecs::test::ToolProcess camera_pc(dir_, {"run", kPipelines + "split_camera_pc.yaml", "--stats", (dir_ / "camera_pc.json").string(),
                                            "--set", "stages.cameras.params.left=tcp://127.0.0.1:" + port_,
                                            "--set", "stages.send.params.address=tcp://0.0.0.0:" + link,
                                            "--set", "stages.send.params.curve_secret_key=" + (dir_ / "camera_pc.key_secret").string(),
                                            "--set", "stages.send.params.curve_clients=" + (dir_ / "allowed").string()},
                                     "camera_pc");
  ASSERT_TRUE(camera_pc.waitForLog("rhecs: running", 20s)) << camera_pc.err();
  const rhecs::test::ToolResult control = runRig(
      "split_control_pc.yaml", {"stages.recv.params.address=tcp://127.0.0.1:" + link,
                                "stages.recv.params.curve_secret_key=" + (dir_ / "control_pc.key_secret").string(),
                                "stages.recv.params.curve_server_key=" + (dir_ / "camera_pc.key").string()});
  EXPECT_EQ(control.exit_code, 0) << control.err;
  // The camera PC is a server: stopped by Ctrl-C, safely, once the control PC is done.
  camera_pc.signal(SIGINT);
  EXPECT_EQ(camera_pc.wait(20s), 130) << camera_pc.err();
  EXPECT_NE(lastLine(camera_pc.err()).find("devices stopped safely"), std::string::npos) << camera_pc.err();
  const nlohmann::json twin = twinStats();
  EXPECT_EQ(figure(twin, "errors", "grasped"), 1);
  EXPECT_EQ(figure(twin, "errors", "released"), 1);
  EXPECT_LT(figure(twin, "errors", "object_on_pad_error_mm"), 3.0);
  EXPECT_LT(figure(twin, "errors", "tip_to_marker_at_grasp_mm"), 3.0);
  expectSafe(twin, 4 * 0.00154);
  const nlohmann::json r = rigStats();
  EXPECT_EQ(figure(r, "task", "success"), 1);
  // The link: the control PC let in, nobody refused, every packet a frame, none foreign.
  const nlohmann::json cam = nlohmann::json::parse(slurp(dir_ / "camera_pc.json"), nullptr, false);
  EXPECT_EQ(figure(cam, "send", "handshakes_allowed"), 1);
  EXPECT_EQ(figure(cam, "send", "handshakes_refused"), 0);
  EXPECT_EQ(figure(r, "recv", "refused"), 0);
  EXPECT_EQ(figure(r, "recv", "received"), figure(r, "task", "frames"));
  EXPECT_LT(figure(r, "recv", "transit_ms_p50"), 20.0);  // one machine: a fraction of a ms when idle

  // The same task in one process, against a twin of its own, for the figures beside it: the
  // link's added latency is its transit (the camera PC's send to the control PC's frame).
  ASSERT_TRUE(startTwin()) << twin_->err();
  const rhecs::test::ToolResult one = runRig();
  EXPECT_EQ(one.exit_code, 0) << one.err;
  const nlohmann::json one_twin = twinStats(), one_rig = rigStats();
  EXPECT_EQ(figure(one_rig, "task", "success"), 1);
  EXPECT_NEAR(figure(twin, "errors", "object_on_pad_error_mm"), figure(one_twin, "errors", "object_on_pad_error_mm"), 1.0);
  std::printf("split: task %g frames, transit p50 %.3f ms, p99 %.3f ms, max %.3f ms; on the pad within %.3f mm | one process: task %g "
              "frames, on the pad within %.3f mm\n",
              figure(r, "task", "frames"), figure(r, "recv", "transit_ms_p50"), figure(r, "recv", "transit_ms_p99"),
              figure(r, "recv", "transit_ms_max"), figure(twin, "errors", "object_on_pad_error_mm"), figure(one_rig, "task", "frames"),
              figure(one_twin, "errors", "object_on_pad_error_mm"));
}

struct Fault {
  const char* fault;
  const char* named;  // what the rig's last line must say
};

class TwinFault : public TwinRig, public ::testing::WithParamInterface<Fault> {};

TEST_P(TwinFault, TheRigFailsNamingTheServoAndTheFingerHolds) {
  ASSERT_TRUE(startTwin({std::string("stages.servos.params.fault=") + GetParam().fault, "stages.servos.params.fault_after_s=1.5"}))
      << twin_->err();
  const rhecs::test::ToolResult rig = runRig();
  EXPECT_EQ(rig.exit_code, 1) << rig.err;
  EXPECT_NE(lastLine(rig.err).find(GetParam().named), std::string::npos) << rig.err;
  const nlohmann::json twin = twinStats();
  // Held: the joints that still listen take the hold; a deaf one stops at its last goal, at
  // most one frame's step (3 rad/s / 60 Hz) on.
  expectSafe(twin, 0.05 + 0.002);
}

INSTANTIATE_TEST_SUITE_P(
    Faults, TwinFault,
    ::testing::Values(Fault{"silent", "servo 2 did not answer the sync read within 50.0 ms (3 tries)"},
                      Fault{"corrupt", "servo 2's answers to the sync read failed their CRC (3 tries)"},
                      Fault{"hardware_error", "servo 2 reports a hardware error: Overload Error"}),
    [](const auto& info) { return std::string(info.param.fault); });

TEST_F(TwinRig, TheCameraStreamStoppingFailsTheRigNamingItsCameraAndTheFingerHolds) {
  ASSERT_TRUE(startTwin({"stages.stream.params.close_after_s=3"})) << twin_->err();
  const rhecs::test::ToolResult rig = runRig();
  EXPECT_EQ(rig.exit_code, 1) << rig.err;
  EXPECT_NE(lastLine(rig.err).find("stage 'cameras' (camera.stereo) failed on frame"), std::string::npos) << rig.err;
  EXPECT_NE(lastLine(rig.err).find("the stream ended"), std::string::npos) << rig.err;
  EXPECT_NE(rig.err.find("safe stop: the finger holds where it stands"), std::string::npos) << rig.err;
  expectSafe(twinStats(), 4 * 0.00154);
}

TEST_F(TwinRig, OneCorruptedAnswerIsRetriedAndTheTaskGoesOn) {
  ASSERT_TRUE(startTwin({"stages.servos.params.fault=corrupt_once", "stages.servos.params.fault_after_s=1.5"})) << twin_->err();
  const rhecs::test::ToolResult rig = runRig();
  EXPECT_EQ(rig.exit_code, 0) << rig.err;
  const nlohmann::json r = rigStats();
  EXPECT_EQ(figure(r, "hand", "bus_crc_errors"), 1);
  // The corrupted answer's try retried once; a late answer on a loaded machine (a timeout) is
  // retried too.
  EXPECT_EQ(figure(r, "hand", "bus_retries"), 1 + figure(r, "hand", "bus_timeouts"));
  EXPECT_LE(figure(r, "hand", "bus_timeouts"), 3);
  expectSafe(twinStats(), 4 * 0.00154);
}

TEST_F(TwinRig, CtrlCAndSigtermStopTheRigSafelyAndTheFingerHolds) {
  for (const int sig : {SIGINT, SIGTERM}) {
    ASSERT_TRUE(startTwin()) << twin_->err();
    std::vector<std::string> args = {"run", kPipelines + "rig_pick_place.yaml",
                                     "--set", "resources.rig.params.file=" + (dir_ / "rig.yaml").string(),
                                     "--set", "resources.finger.params.file=" + (dir_ / "finger.yaml").string(),
                                     "--set", "resources.bus.params.port=" + (dir_ / "servos").string(),
                                     "--set", "stages.cameras.params.left=tcp://127.0.0.1:" + port_};
    rhecs::test::ToolProcess rig(dir_, args, "rig" + std::to_string(sig));
    ASSERT_TRUE(rig.waitForLog("grip servo id 4", 20s)) << rig.err();
    std::this_thread::sleep_for(3s);  // on its way to the box, moving
    rig.signal(sig);
    const std::optional<int> code = rig.wait(20s);
    ASSERT_TRUE(code);
    EXPECT_EQ(*code, 128 + sig) << rig.err();
    EXPECT_NE(rig.err().find("safe stop: the finger holds where it stands"), std::string::npos) << rig.err();
    expectSafe(twinStats(), 4 * 0.00154);
  }
}

TEST_F(TwinRig, NoCommandForAWatchdogPeriodAndTheFingerHolds) {
  ASSERT_TRUE(startTwin()) << twin_->err();
  // 4 frames a second: 250 ms between commands, the watchdog's 100 ms pass after each.
  const rhecs::test::ToolResult rig =
      rhecs::test::runTool(dir_, {"run", kPipelines + "rig_move.yaml", "--stats", (dir_ / "rig.json").string(),
                                  "--set", "resources.finger.params.file=" + (dir_ / "finger.yaml").string(),
                                  "--set", "resources.bus.params.port=" + (dir_ / "servos").string(),
                                  "--set", "resources.servos.params.watchdog_ms=100", "--set", "run.rate_hz=4",
                                  "--set", "run.frames=8"});
  EXPECT_EQ(rig.exit_code, 0) << rig.err;
  EXPECT_NE(rig.err.find("no command for 100 ms: the finger holds (watchdog)"), std::string::npos) << rig.err;
  EXPECT_GE(figure(rigStats(), "hand", "watchdog_holds"), 6);
  const nlohmann::json twin = twinStats();
  expectSafe(twin, 4 * 0.00154);
  EXPECT_EQ(figure(twin, "servos", "finger_servos_with_torque_on"), 3);  // it holds
}

TEST_F(TwinRig, OnStopTorqueOffLeavesTheFingerLimp) {
  ASSERT_TRUE(startTwin()) << twin_->err();
  const rhecs::test::ToolResult rig =
      rhecs::test::runTool(dir_, {"run", kPipelines + "rig_move.yaml", "--set", "resources.finger.params.file=" + (dir_ / "finger.yaml").string(),
                                  "--set", "resources.bus.params.port=" + (dir_ / "servos").string(),
                                  "--set", "resources.servos.params.on_stop=torque_off", "--set", "run.frames=30"});
  EXPECT_EQ(rig.exit_code, 0) << rig.err;
  EXPECT_NE(rig.err.find("safe stop: the finger's torque is off"), std::string::npos) << rig.err;
  EXPECT_EQ(figure(twinStats(), "servos", "finger_servos_with_torque_on"), 0);
}

TEST_F(TwinRig, TheHeadsFollowWithinTheirLimitsAndSpeed) {
  ASSERT_TRUE(startTwin()) << twin_->err();
  const fs::path pipeline = dir_ / "heads.yaml";
  std::ofstream(pipeline) << "name: heads\n"
                             "resources:\n"
                             "  bus: { type: dynamixel.bus, params: { port: " << (dir_ / "servos").string() << " } }\n"
                             "stages:\n"
                             "  sweep: { type: test.pan_tilt_sweep, params: { amplitude_rad: 2.0, frequency_hz: 2 } }\n"
                             "  heads: { type: dynamixel.pan_tilt, in: { command: sweep.command }, params: { bus: bus } }\n"
                             "run: { frames: 120, max_in_flight: 1, clock: realtime, rate_hz: 60 }\n";
  const rhecs::test::ToolResult rig = rhecs::test::runTool(dir_, {"run", pipeline.string(), "--plugin-path=" RHECS_TEST_PLUGIN_DIR});
  EXPECT_EQ(rig.exit_code, 0) << rig.err;
  const nlohmann::json twin = twinStats();
  EXPECT_EQ(figure(twin, "servos", "head_goals_outside_limits"), 0);
  EXPECT_EQ(figure(twin, "servos", "head_goal_steps_over_speed"), 0);
  EXPECT_GT(figure(twin, "servos", "instructions"), 120);
}

TEST_F(TwinRig, AHoldOfThePositionsLastReadIsAHoldHoweverLateAndAFastStepStillCounts) {
  // ServoGroup::hold reads the present positions, then writes them as the goals; heads moving at
  // full speed go on moving in between. A loaded machine's delay between the two (100 ms here,
  // six frames of the twin's) made the twin count the hold as a step too fast.
  ASSERT_TRUE(startTwin()) << twin_->err();
  using namespace rhecs::dynamixel;
  ServoBus bus(std::make_unique<SerialPort>((dir_ / "servos").string(), 1000000));
  const std::vector<std::uint8_t> heads = {5, 6, 7, 8};
  const auto present = [&] {
    std::vector<std::int32_t> ticks;
    for (const Bytes& d : bus.syncRead(reg::present_position.address, 4, heads))
      ticks.push_back(static_cast<std::int32_t>(getLE(d.data(), 4)));
    return ticks;
  };
  const auto write = [&](const std::vector<std::int32_t>& ticks) {
    std::vector<std::pair<std::uint8_t, std::uint32_t>> goals;
    for (std::size_t i = 0; i < heads.size(); ++i) goals.emplace_back(heads[i], static_cast<std::uint32_t>(ticks[i]));
    bus.syncWrite(reg::goal_position, goals);
  };
  // The heads set off towards 0.92 rad (600 ticks) at the world's 1 rad/s: the first goals, which
  // the twin checks against the limits only.
  write(std::vector<std::int32_t>(4, 2048 + 600));
  std::this_thread::sleep_for(200ms);
  const std::vector<std::int32_t> read = present();  // some 0.2 rad on, still moving
  std::this_thread::sleep_for(100ms);                // ~0.1 rad (65 ticks) further
  write(read);                                       // the hold
  std::this_thread::sleep_for(150ms);
  // Not a hold: 600 ticks back at once from where the heads stand, far over the speed limit.
  std::vector<std::int32_t> step = present();
  for (std::int32_t& t : step) t -= 600;
  write(step);
  const nlohmann::json twin = twinStats();
  EXPECT_EQ(figure(twin, "servos", "head_goals_outside_limits"), 0);
  EXPECT_EQ(figure(twin, "servos", "head_goal_steps_over_speed"), 1);  // the step; the hold is no step
}

}  // namespace
