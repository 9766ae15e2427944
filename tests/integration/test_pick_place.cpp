// The pick-and-place task on the simulator, judged by its ground truth.
#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <map>
#include <sstream>

#include "rhecs/domain/finger_kinematics.hpp"

#include "pipeline_helpers.hpp"

namespace {
std::map<std::string, double> run(const std::string& file, const std::vector<std::string>& overrides) {
  rhecs::RunResult r = rhecs::test::runPipelineFile(file, overrides);
  EXPECT_EQ(r.status, rhecs::RunStatus::Completed) << r.error;
  return rhecs::test::summaries(r);
}
std::string level(const char* l) { return std::string("resources.world.params.calibration_error=") + l; }
}  // namespace

TEST(PickPlace, TheVisualServoGraspsToHalfAMillimetreWhateverTheCalibration) {
  // The closed loop rests where the fingertip and the marker coincide in both images, so the
  // calibration error of the rig and finger it uses does not reach the result (SPEC §5). Measured
  // 0.037 / 0.044 / 0.043 mm at none / moderate / large (σ = 2 noise): goal ≤ 0.5 mm, the three
  // within 0.2 mm of each other. Bounds here: 0.2 mm and 0.1 mm, room for other noise draws.
  double lo = 1e9, hi = 0;
  for (const char* l : {"none", "moderate", "large"}) {
    auto m = run("sim_pick_place.yaml", {level(l)});
    EXPECT_EQ(m.at("task.success"), 1.0) << l;
    EXPECT_EQ(m.at("errors.success"), 1.0) << l;
    ASSERT_TRUE(m.count("errors.reach_error_mm")) << l;
    EXPECT_LT(m.at("errors.reach_error_mm"), 0.2) << l;
    lo = std::min(lo, m.at("errors.reach_error_mm")), hi = std::max(hi, m.at("errors.reach_error_mm"));
    // The box ends up on the pad; where exactly depends on the model (the place point is an
    // offset from the pad's marker through the believed rig): 0.02 / 2.4 / 4.5 mm measured.
    EXPECT_LT(m.at("errors.object_on_pad_error_mm"), 7.0) << l;
  }
  EXPECT_LT(hi - lo, 0.1);
}

TEST(PickPlace, TheModelBasedTaskIsExactOnlyWithAnExactModel) {
  // Triangulate, IK, move: exact models give the target to its detection error (0.05 mm
  // measured); half a milliradian of camera orientation error, a millimetre of position and a
  // pixel of image centre put it 2.7 mm off; `moderate` errors put the target out of reach.
  auto exact = run("sim_pick_place_model_based.yaml", {level("none")});
  EXPECT_EQ(exact.at("task.success"), 1.0);
  EXPECT_LT(exact.at("errors.reach_error_mm"), 0.2);
  auto mild = run("sim_pick_place_model_based.yaml",
                  {level("none"), "resources.world.params.error_orientation_rad=0.0005", "resources.world.params.error_position_m=0.001",
                   "resources.world.params.error_centre_px=1"});
  EXPECT_EQ(mild.at("task.success"), 1.0);
  EXPECT_GT(mild.at("errors.reach_error_mm"), 1.0);
  auto moderate = run("sim_pick_place_model_based.yaml", {level("moderate")});
  EXPECT_EQ(moderate.at("task.success"), 0.0);
  EXPECT_LT(moderate.at("task.frames"), 5.0);  // reported at once, never commanded
}

TEST(PickPlace, AFingertipThatIsNeverSeenFailsTheTaskAfterTheTimeout) {
  // No pixel is that bright: the tip detector finds nothing, the servo holds, and after
  // lost_timeout_s (0.5 s = 30 frames) the task fails and ends the run.
  auto m = run("sim_pick_place.yaml", {"stages.tip.params.intensity_min=255", "stages.tip.params.min_area_px=100000",
                                       "stages.tip.params.max_area_px=100000"});
  EXPECT_EQ(m.at("task.success"), 0.0);
  EXPECT_EQ(m.at("task.phases_done"), 1.0);  // failed in the approach
  EXPECT_NEAR(m.at("task.frames"), 32.0, 2.0);
}

TEST(PickPlace, TheTwoPipelineFilesDifferOnlyInTheController) {
  auto read = [](const char* f) {
    std::ifstream in(std::string(RHECS_SOURCE_DIR) + "/pipelines/" + f);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  std::string a = read("sim_pick_place.yaml"), b = read("sim_pick_place_model_based.yaml");
  ASSERT_FALSE(a.empty());
  auto replace = [](std::string s, const std::string& from, const std::string& to) {
    const auto at = s.find(from);
    return at == std::string::npos ? s : s.replace(at, from.size(), to);
  };
  b = replace(replace(b, "controller: model_based,", "controller: visual_servo,"), "name: sim_pick_place_model_based",
              "name: sim_pick_place");
  b = replace(b, "sim_pick_place_model_based.csv", "sim_pick_place.csv");
  EXPECT_EQ(a, b);
}

TEST(PickPlace, TheReadmesFirstCommandRunsThisTask) {
  std::ifstream in(std::string(RHECS_SOURCE_DIR) + "/README.md");
  std::string line;
  while (std::getline(in, line) && line.rfind("    bash .ci/deps", 0) != 0) {}
  const std::string tail = "build/bin/rhecs run pipelines/sim_pick_place.yaml";
  ASSERT_GE(line.size(), tail.size());
  EXPECT_EQ(line.substr(line.size() - tail.size()), tail);
}

TEST(PickPlace, EveryCommandIsWithinTheJointAndSpeedLimits) {
  // The recorder's row of every frame: a velocity command never over a joint's speed limit, and
  // never taking a joint past its position limit within the frame (1/60 s); a position target
  // always within the limits. Both controllers, at the calibration error that stresses them most
  // (large for the servo; none for the model-based one, which fails at once otherwise).
  const rhecs::JointLimits limits;  // the default finger's, which the world uses
  for (const auto& [file, lvl] : {std::pair{"sim_pick_place.yaml", "large"}, std::pair{"sim_pick_place_model_based.yaml", "none"}}) {
    const std::string csv = std::string(::testing::TempDir()) + "/limits.csv";
    auto m = run(file, {level(lvl), "stages.record.params.csv=" + csv});
    EXPECT_EQ(m.at("task.success"), 1.0) << file;
    std::ifstream in(csv);
    std::string line;
    std::getline(in, line);  // header
    int rows = 0;
    while (std::getline(in, line)) {
      std::vector<std::string> cell;
      std::stringstream ss(line);
      for (std::string c; std::getline(ss, c, ',');) cell.push_back(c);
      ASSERT_GE(cell.size(), 13u) << line;
      const Eigen::Vector3d q(std::stod(cell[4]), std::stod(cell[5]), std::stod(cell[6]));
      const Eigen::Vector3d u(std::stod(cell[9]), std::stod(cell[10]), std::stod(cell[11]));
      if (cell[8] == "velocity") {
        for (int j = 0; j < 3; ++j) ASSERT_LE(std::abs(u[j]), limits.max_speed_rad_s[j] * (1 + 1e-9)) << file << ": " << line;
        ASSERT_TRUE(limits.contains(q + u / 60.0, 1e-9)) << file << ": " << line;
      } else {
        ASSERT_EQ(cell[8], "position") << line;
        ASSERT_TRUE(limits.contains(u, 1e-9)) << file << ": " << line;
      }
      ++rows;
    }
    EXPECT_GT(rows, 100) << file;
    // And at every step of the 140 Hz joint loop: the loop never had to hold a command back from a
    // position limit, nor (velocity commands) from a speed limit. A position target is reached
    // as fast as the joints may go: there the speed limit is the loop's to apply.
    EXPECT_GT(m.at("hand.loop_steps"), 2.0 * rows) << file;  // 140 Hz against 60
    EXPECT_EQ(m.at("hand.position_limited_steps"), 0.0) << file;
    if (std::string(file) == "sim_pick_place.yaml") {
      EXPECT_EQ(m.at("hand.speed_limited_steps"), 0.0) << file;
    }
  }
}

TEST(PickPlace, AnUnreachableTargetIsNeverCommanded) {
  // The box 25 cm out, beyond the finger's 12.4 cm reach: control.ik holds on every frame, and
  // control.model_based fails on its first.
  const std::string far = "resources.world.params.object_xy_m=[0.25, 0.0]";
  auto ik = run("sim_reach_ik.yaml", {level("none"), far, "run.frames=20"});
  EXPECT_EQ(ik.at("ik.frames_commanded"), 0.0);
  EXPECT_EQ(ik.at("ik.frames_held"), 20.0);
  auto mb = run("sim_reach.yaml", {level("none"), far, "stages.reach.type=control.model_based"});
  EXPECT_EQ(mb.at("reach.success"), 0.0);
  auto vs = run("sim_reach.yaml", {level("none")});
  EXPECT_EQ(vs.at("reach.success"), 1.0);
  EXPECT_LT(vs.at("errors.reach_error_mm"), 0.2);  // 0.031 mm measured
}
