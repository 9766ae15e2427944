// The pick-and-place task on the simulator, judged by its ground truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>
#include <thread>

#include "rhecs/domain/finger_kinematics.hpp"
#include "rhecs/domain/taught_place.hpp"

#include "pipeline_helpers.hpp"

namespace {
/// The run's summaries; the run must end as `expected` (a failed task is TaskFailed).
std::map<std::string, double> run(const std::string& file, std::vector<std::string> overrides,
                                  rhecs::RunStatus expected = rhecs::RunStatus::Completed, std::string* error = nullptr) {
  // The pick-and-place files record to one path; the tests run at once (ctest -j), each in a
  // process of its own, and a path is one run's at a time: each run records to a file of its own.
  static std::atomic<int> n = 0;
  const bool records = file.rfind("sim_pick_place", 0) == 0 && file != "sim_pick_place_taught.yaml";  // that one has no recorder
  const bool chosen = std::any_of(overrides.begin(), overrides.end(), [](const std::string& o) { return o.rfind("stages.record.", 0) == 0; });
  if (records && !chosen)
    overrides.push_back("stages.record.params.csv=" + std::string(::testing::TempDir()) + "/pick_place_" +
                        std::to_string(::getpid()) + "_" + std::to_string(n++) + ".csv");
  rhecs::RunResult r = rhecs::test::runPipelineFile(file, overrides);
  EXPECT_EQ(r.status, expected) << r.error;
  if (error) *error = r.error;
  return rhecs::test::summaries(r);
}
std::vector<std::string> lines(const char* file) {
  std::ifstream in(std::string(RHECS_SOURCE_DIR) + "/pipelines/" + file);
  std::vector<std::string> out;
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}
std::string level(const char* l) { return std::string("resources.world.params.calibration_error=") + l; }

/// The pick-and-place run at each seed, two at a time (each run is an engine of its own).
std::vector<std::map<std::string, double>> runSeeds(const std::vector<std::string>& overrides, int seeds) {
  std::vector<std::map<std::string, double>> out(seeds);
  std::atomic<int> next = 0;
  auto work = [&] {
    for (int i; (i = next++) < seeds;) {
      auto with = overrides;
      with.push_back("resources.world.params.seed=" + std::to_string(i + 1));
      out[i] = run("sim_pick_place.yaml", with);
    }
  };
  std::thread other(work);
  work();
  other.join();
  return out;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? NAN : v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

/// The recorder's rows (cells) of one phase, the last `n` of them.
std::vector<std::vector<std::string>> lastRows(const std::string& csv, const std::string& phase, std::size_t n) {
  std::ifstream in(csv);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::vector<std::string> cell;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) cell.push_back(c);
    if (cell.size() >= 17 && cell[2] == phase) rows.push_back(cell);
  }
  if (rows.size() > n) rows.erase(rows.begin(), rows.end() - static_cast<std::ptrdiff_t>(n));
  return rows;
}

/// How often a series went from the quarter of its range nearest its least to the quarter
/// nearest its greatest, or back: a limit cycle swings at every jump, a ramp once.
int swings(const std::vector<double>& x) {
  const auto [lo, hi] = std::minmax_element(x.begin(), x.end());
  int n = 0, side = 0;
  for (double v : x) {
    const double t = (v - *lo) / std::max(*hi - *lo, 1e-12);
    const int now = t > 0.75 ? 1 : t < 0.25 ? -1 : side;
    n += side != 0 && now != side;
    side = now;
  }
  return n;
}
}  // namespace

TEST(PickPlace, TheVisualServoGraspsToHalfAMillimetreWhateverTheCalibration) {
  // The closed loop rests where the fingertip and the marker coincide in both images, so the
  // calibration error of the rig and finger it uses does not reach the result (paper §9; domain/README.md §5.3). Measured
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
  // The graph's chain: undistort, triangulate, IK, move. Exact models give the target to its
  // detection error (0.03 mm measured); half a milliradian of camera orientation error, a
  // millimetre of position and a pixel of image centre put it 2.7 mm off; `moderate` errors put
  // the target out of reach: the task fails at once, exit 1, never commanded.
  auto exact = run("sim_pick_place_model_based.yaml", {level("none")});
  EXPECT_EQ(exact.at("task.success"), 1.0);
  EXPECT_LT(exact.at("errors.reach_error_mm"), 0.2);
  EXPECT_LT(exact.at("errors.object_on_pad_error_mm"), 0.5);
  auto mild = run("sim_pick_place_model_based.yaml",
                  {level("none"), "resources.world.params.error_orientation_rad=0.0005", "resources.world.params.error_position_m=0.001",
                   "resources.world.params.error_centre_px=1"});
  EXPECT_EQ(mild.at("task.success"), 1.0);
  EXPECT_GT(mild.at("errors.reach_error_mm"), 1.0);
  std::string why;
  auto moderate = run("sim_pick_place_model_based.yaml", {level("moderate")}, rhecs::RunStatus::TaskFailed, &why);
  EXPECT_EQ(moderate.at("task.success"), 0.0);
  EXPECT_LT(moderate.at("task.frames"), 5.0);  // reported at once
  EXPECT_EQ(moderate.at("control.frames_commanded"), 0.0);
  EXPECT_NE(why.find("stage 'task' (control.pick_place), frame 1: the goal is unreachable for the believed finger"),
            std::string::npos) << why;
}

TEST(PickPlace, SwappingTheTriangulationStageChangesWhatTheTaskRuns) {
  // The model-based task triangulates through the graph's stage: the optimal method and the DLT
  // give the same exact-model result as the midpoint (all three are exact on exact pixels), but
  // a different one under a calibration error, since they weigh the two rays differently.
  const std::vector<std::string> mild = {level("none"), "resources.world.params.error_orientation_rad=0.0005",
                                         "resources.world.params.error_position_m=0.001"};
  auto midpoint = run("sim_pick_place_model_based.yaml", mild);
  auto with = mild;
  with.push_back("stages.triangulate.type=geometry.triangulate_optimal");
  auto optimal = run("sim_pick_place_model_based.yaml", with);
  EXPECT_EQ(optimal.at("task.success"), 1.0);
  EXPECT_GT(std::abs(optimal.at("errors.reach_error_mm") - midpoint.at("errors.reach_error_mm")), 1e-4)
      << optimal.at("errors.reach_error_mm") << " vs " << midpoint.at("errors.reach_error_mm");
}

TEST(PickPlace, AFingertipThatIsNeverSeenFailsTheTaskAfterTheTimeout) {
  // No pixel is that bright: the tip detector finds nothing, the servo holds, and after
  // lost_timeout_s (0.5 s = 30 frames) it says so; the task reads it on the next frame, fails,
  // and ends the run: exit status 1, the reason last.
  std::string why;
  auto m = run("sim_pick_place.yaml", {"stages.tip.params.intensity_min=255", "stages.tip.params.min_area_px=100000",
                                       "stages.tip.params.max_area_px=100000"}, rhecs::RunStatus::TaskFailed, &why);
  EXPECT_EQ(m.at("task.success"), 0.0);
  EXPECT_EQ(m.at("task.phases_done"), 1.0);  // failed in the approach
  EXPECT_NEAR(m.at("task.frames"), 33.0, 2.0);
  EXPECT_NE(why.find("the fingertip has not been seen by both cameras for 0.5"), std::string::npos) << why;
}

TEST(PickPlace, TheTwoPipelineFilesDifferOnlyInTheController) {
  // The model-based file is the visual-servo one with the controller's lines replaced by the
  // model-based chain (undistort, triangulate, control.model_based), and its own name and CSV.
  const std::vector<std::string> a = lines("sim_pick_place.yaml"), b = lines("sim_pick_place_model_based.yaml");
  ASSERT_FALSE(a.empty());
  std::vector<std::string> only_a, only_b;
  for (const auto& l : a)
    if (std::find(b.begin(), b.end(), l) == b.end()) only_a.push_back(l);
  for (const auto& l : b)
    if (std::find(a.begin(), a.end(), l) == a.end()) only_b.push_back(l);
  ASSERT_EQ(only_a.size(), 4u) << "name, the servo's two lines, the CSV";
  EXPECT_EQ(only_a[0], "name: sim_pick_place");
  EXPECT_NE(only_a[1].find("type: control.visual_servo"), std::string::npos);
  ASSERT_EQ(only_b.size(), 6u) << "name, undistort, triangulate, the model-based controller's two lines, the CSV";
  EXPECT_NE(only_b[1].find("type: geometry.undistort"), std::string::npos);
  EXPECT_NE(only_b[2].find("type: geometry.triangulate_midpoint"), std::string::npos);
  EXPECT_NE(only_b[3].find("type: control.model_based"), std::string::npos);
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
  // The box 25 cm out, beyond the finger's 12.4 cm reach: control.model_based says so on its
  // first frame with a goal, never commands it, and the task fails the run with the reason.
  const std::string far = "resources.world.params.object_xy_m=[0.25, 0.0]";
  std::string why;
  auto mb = run("sim_reach_model_based.yaml", {level("none"), far}, rhecs::RunStatus::TaskFailed, &why);
  EXPECT_EQ(mb.at("reach.success"), 0.0);
  EXPECT_EQ(mb.at("control.frames_commanded"), 0.0);
  EXPECT_NE(why.find("stage 'reach' (control.reach), frame 1: the goal is unreachable"), std::string::npos) << why;
  auto vs = run("sim_reach.yaml", {level("none")});
  EXPECT_EQ(vs.at("reach.success"), 1.0);
  EXPECT_LT(vs.at("errors.reach_error_mm"), 0.2);  // 0.031 mm measured
  auto near = run("sim_reach_model_based.yaml", {level("none")});
  EXPECT_EQ(near.at("reach.success"), 1.0);
  EXPECT_LT(near.at("errors.reach_error_mm"), 0.2);
}

TEST(PickPlace, ARunThatEndsBeforeTheTaskIsDoneHasFailedIt) {
  // run.frames stops the run in the approach: the task did not do what it was asked.
  std::string why;
  auto m = run("sim_pick_place.yaml", {"run.frames=40"}, rhecs::RunStatus::TaskFailed, &why);
  EXPECT_EQ(m.at("task.success"), 0.0);
  EXPECT_NE(why.find("at the end of the run: the run ended in phase approach, before the task was done"), std::string::npos)
      << why;
}

namespace {
/// Backlash makes the integral drive the motor across the dead band, the link jump past the goal,
/// and the tip hunt about it: the error a square wave of ± a few tenths of a pixel, a period of
/// one to two seconds, whose short-window mean never held within the 0.05 px of the converged
/// test (at 0.01 rad every run timed out in the approach, reach or lift; at 0.02 rad in the
/// approach). The servo's hunting test arrives as the tip passes the goal. Measured over seeds
/// 1-10: grasp median 0.051 mm (worst 0.125) at 0.01 rad, 0.098 mm (worst 0.227) at 0.02 rad,
/// box on the pad within 2.6 mm; without backlash the figures are those of the converged test.
/// The 0.1 mm bound on the median is the requirement's, with little room at 0.02 rad: there one
/// joint passes through the goal while the others dwell about 0.1 mm off it.
void expectPickAndPlaceWithBacklash(double backlash_rad) {
  const auto runs = runSeeds({"resources.world.params.backlash_rad=" + std::to_string(backlash_rad)}, 10);
  std::vector<double> grasp_mm;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const auto& m = runs[i];
    ASSERT_TRUE(m.count("task.success")) << "seed " << i + 1;
    EXPECT_EQ(m.at("task.success"), 1.0) << "seed " << i + 1;
    EXPECT_EQ(m.at("errors.success"), 1.0) << "seed " << i + 1;
    if (m.count("errors.reach_error_mm")) grasp_mm.push_back(m.at("errors.reach_error_mm"));
    if (m.count("errors.object_on_pad_error_mm")) {
      EXPECT_LT(m.at("errors.object_on_pad_error_mm"), 7.0) << "seed " << i + 1;
    }
  }
  ASSERT_EQ(grasp_mm.size(), runs.size());
  EXPECT_LE(median(grasp_mm), 0.1);
  EXPECT_LT(*std::max_element(grasp_mm.begin(), grasp_mm.end()), 0.5);  // the 0.5 mm goal of the first test
}
}  // namespace

// PickPlaceOverSeeds: ten whole runs each, the statistics of the task over seeds. They run in
// the Release suite; CI's sanitizer pass leaves them out (.ci/run: the code they run is that of
// the single-seed tests, at ten times the time).
TEST(PickPlaceOverSeeds, TenMilliradiansOfBacklashNoLongerKeepTheServoFromArriving) { expectPickAndPlaceWithBacklash(0.01); }

TEST(PickPlaceOverSeeds, TwentyMilliradiansOfBacklashNoLongerKeepTheServoFromArriving) { expectPickAndPlaceWithBacklash(0.02); }

namespace {
/// Camera noise σ grey levels (the default is 2): the detectors learn their windows, segment a
/// box mean of the image, start by shape and follow their blobs. Before issue 13 the fingertip was
/// lost in the approach at σ = 16 (55 px image error), and at σ = 24 the box marker's first
/// detection took a patch of table noise. Measured over seeds 1-10: grasp median 0.20 mm (worst
/// 0.49) at σ = 16, 0.23 mm (worst 0.57) at σ = 24; box on the pad within 2.9 and 3.6 mm
/// (pipelines/batch/noise.yaml).
void expectPickAndPlaceAtNoise(double sigma) {
  const auto runs = runSeeds({"stages.cameras.params.noise_sigma=" + std::to_string(sigma)}, 10);
  std::vector<double> grasp_mm;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const auto& m = runs[i];
    ASSERT_TRUE(m.count("task.success")) << "seed " << i + 1;
    EXPECT_EQ(m.at("task.success"), 1.0) << "seed " << i + 1;
    ASSERT_TRUE(m.count("errors.reach_error_mm")) << "seed " << i + 1;
    grasp_mm.push_back(m.at("errors.reach_error_mm"));
    EXPECT_LT(m.at("errors.reach_error_mm"), 1.0) << "seed " << i + 1;
    ASSERT_TRUE(m.count("errors.object_on_pad_error_mm")) << "seed " << i + 1;
    EXPECT_LT(m.at("errors.object_on_pad_error_mm"), 7.0) << "seed " << i + 1;  // the pad's own bound, as above
  }
  EXPECT_LT(median(grasp_mm), 0.5);  // the 0.5 mm goal of the first test, on the median
}
}  // namespace

TEST(PickPlaceOverSeeds, SucceedsOnTenSeedsAtPixelNoiseSixteen) { expectPickAndPlaceAtNoise(16); }

TEST(PickPlaceOverSeeds, SucceedsOnTenSeedsAtPixelNoiseTwentyFour) { expectPickAndPlaceAtNoise(24); }

TEST(PickPlace, APhaseThatTimesOutSaysWhetherTheTipWasStuckOrHunting) {
  // The message carries the servo's figures of its error over the last 120 frames (2 s); the
  // recorder's rows say what the error measured and what the finger truly did then.
  const std::string csv = std::string(::testing::TempDir()) + "/timeout_" + std::to_string(::getpid()) + ".csv";
  double mean_px = 0, amplitude_px = 0;
  auto figures = [&](const std::string& why, const char* how) {
    const std::string head = "phase approach did not finish within 6.00 s: mean image error ";
    const auto at = why.find(head);
    ASSERT_NE(at, std::string::npos) << why;
    ASSERT_EQ(std::sscanf(why.c_str() + at + head.size(), "%lf px over the last 120 frames, ", &mean_px), 1) << why;
    const auto pm = why.find(how);
    ASSERT_NE(pm, std::string::npos) << why;
    ASSERT_EQ(std::sscanf(why.c_str() + pm + std::string(how).size(), "%lf", &amplitude_px), 1) << why;
  };

  // The box 13 cm out, beyond the finger's reach: the servo runs the joints to their limits and
  // the tip stays there, 27 mm from its goal, every true joint still to 1 mrad.
  std::string why;
  run("sim_pick_place.yaml", {"resources.world.params.object_xy_m=[0.13, 0.0]", "stages.record.params.csv=" + csv},
      rhecs::RunStatus::TaskFailed, &why);
  figures(why, "not moving (±");
  auto rows = lastRows(csv, "approach", 120);
  ASSERT_EQ(rows.size(), 120u);
  double sum_px = 0;
  for (const auto& r : rows) sum_px += std::stod(r[3]);
  EXPECT_NEAR(mean_px, sum_px / 120, 0.02 * mean_px);  // the error held still: its mean is every frame's
  EXPECT_GT(mean_px, 5.0);
  EXPECT_LT(amplitude_px, 0.1 * mean_px);
  for (int j = 13; j <= 15; ++j) {
    std::vector<double> q;
    for (const auto& r : rows) q.push_back(std::stod(r[j]));
    EXPECT_LT(*std::max_element(q.begin(), q.end()) - *std::min_element(q.begin(), q.end()), 1e-3) << "joint " << j - 12;
  }
  EXPECT_GT(std::stod(rows.back()[16]), 10.0);

  // 20 mrad of backlash with the hunting test shut (its band no wider than the tolerance): the
  // tip hunts about its goal as it did before that test, and the phase times out. The mean is
  // near the goal, the swing the size of the error the servo measured; the true joints swing.
  run("sim_pick_place.yaml", {"resources.world.params.backlash_rad=0.02", "stages.control.params.arrive_band_px=0.05",
                              "stages.record.params.csv=" + csv}, rhecs::RunStatus::TaskFailed, &why);
  figures(why, "oscillating ±");
  rows = lastRows(csv, "approach", 120);
  ASSERT_EQ(rows.size(), 120u);
  double largest_px = 0;
  for (const auto& r : rows) largest_px = std::max(largest_px, std::stod(r[3]));
  EXPECT_LT(mean_px, 0.5 * amplitude_px);
  EXPECT_GT(amplitude_px, 0.1);
  EXPECT_LE(amplitude_px, largest_px * 1.0001);
  EXPECT_GE(amplitude_px, 0.5 * largest_px);
  int joint_swings = 0;
  for (int j = 13; j <= 15; ++j) {
    std::vector<double> q;
    for (const auto& r : rows) q.push_back(std::stod(r[j]));
    joint_swings = std::max(joint_swings, swings(q));
  }
  EXPECT_GE(joint_swings, 2);
}

namespace {
/// Teaches the place (pipelines/sim_teach_place.yaml) into a file of this process's own; its path.
std::string teachPlace() {
  static const std::string file = [] {
    const std::string path = std::string(::testing::TempDir()) + "/taught_place_" + std::to_string(::getpid()) + ".yaml";
    std::remove(path.c_str());
    rhecs::RunResult r = rhecs::test::runPipelineFile("sim_teach_place.yaml", {"stages.teach.params.file=" + path});
    EXPECT_EQ(r.status, rhecs::RunStatus::Completed) << r.error;
    return path;
  }();
  return file;
}
std::string taughtFile(const std::string& path) { return "stages.task.params.place_file=" + path; }
}  // namespace

TEST(TaughtPlace, TheTeachingPipelineWritesThePlaceFile) {
  // The box on the pad, its marker seen by both cameras over 60 frames: the mean of its pixels,
  // the noise's spread over them, the views' size; the task's file reads back what was written.
  const rhecs::TaughtPlace t = rhecs::loadTaughtPlace(teachPlace());
  EXPECT_EQ(t.feature, "object_marker");
  EXPECT_EQ(t.frames, 60);
  EXPECT_EQ(t.image_width_px, 640);
  EXPECT_EQ(t.image_height_px, 480);
  EXPECT_TRUE(rhecs::insideImage(t.pixel_px, 640, 480));
  EXPECT_GT(t.spread_px.minCoeff(), 0.0);  // the camera noise moves the centroid from frame to frame
  EXPECT_LT(t.spread_px.maxCoeff(), 0.05);  // 0.005 px measured
  // Where the box starts (sim_pick_place.yaml), 6.5 cm from the pad, its marker is tens of pixels away.
  auto start = run("sim_teach_place.yaml", {"resources.world.params.object_xy_m=[0.075, -0.03]",
                                            "stages.teach.params.file=" + teachPlace() + ".start"});
  const rhecs::TaughtPlace s = rhecs::loadTaughtPlace(teachPlace() + ".start");
  EXPECT_GT((s.pixel_px - t.pixel_px).cwiseAbs().maxCoeff(), 20.0);
  EXPECT_EQ(start.at("teach.taught"), 1.0);
}

TEST(TaughtPlace, AtLargeCalibrationErrorTheTaughtPlaceLandsTheBoxWithinHalfAMillimetre) {
  // The place goal is the marker's taught pixels: the tip, which took the marker's place at the
  // grasp, goes back to them, and the box with it, whatever the believed rig. The offset from the
  // pad through the believed rig puts it 4.5 mm off on this seed.
  const std::vector<std::string> large = {level("large"), "resources.world.params.seed=1"};
  auto with = large;
  with.push_back(taughtFile(teachPlace()));
  auto taught = run("sim_pick_place_taught.yaml", with);
  EXPECT_EQ(taught.at("task.success"), 1.0);
  ASSERT_TRUE(taught.count("errors.object_on_pad_error_mm"));
  EXPECT_LE(taught.at("errors.object_on_pad_error_mm"), 0.5);
  ASSERT_TRUE(taught.count("errors.place_error_mm"));
  EXPECT_LE(taught.at("errors.place_error_mm"), 0.5);  // the tip, too, truly where the goal is
  with = large;
  with.push_back(taughtFile(""));
  auto offset = run("sim_pick_place_taught.yaml", with);
  EXPECT_EQ(offset.at("task.success"), 1.0);
  EXPECT_GT(offset.at("errors.object_on_pad_error_mm"), 2.0 * taught.at("errors.object_on_pad_error_mm") + 0.5);
}

TEST(TaughtPlace, ValidateRefusesABadPlacePxWithItsLine) {
  // The contract's rule: four finite numbers, each within [0, 10000] px (or none at all).
  std::ifstream in(std::string(RHECS_SOURCE_DIR) + "/pipelines/sim_pick_place_taught.yaml");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str(), taught = "place_file: recording/taught_place.yaml";
  const auto at = text.find(taught);
  ASSERT_NE(at, std::string::npos);
  const int line = static_cast<int>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(at), '\n')) + 1;
  for (const auto& [px, why] : {std::pair{"[100, 200, 300]", "expects exactly 4 numbers (or none), got 3"},
                                std::pair{"[100, 200, .nan, 240]", "is not a number"},
                                std::pair{"[100, -3, 300, 240]", "is out of range"}}) {
    std::string bad = text;
    bad.replace(at, taught.size(), std::string("place_px: ") + px);
    auto l = rhecs::loadPipelineText(bad, "bad.yaml", rhecs::test::projectPlugins());
    ASSERT_FALSE(l.ok()) << px;
    ASSERT_FALSE(l.errors.empty());
    EXPECT_EQ(l.errors[0].str().rfind("bad.yaml:" + std::to_string(line) + ":", 0), 0u) << l.errors[0].str();
    EXPECT_NE(l.errors[0].str().find(why), std::string::npos) << l.errors[0].str();
  }
  std::string good = text;
  good.replace(at, taught.size(), "place_px: [100, 200, 300, 240]");
  EXPECT_TRUE(rhecs::loadPipelineText(good, "good.yaml", rhecs::test::projectPlugins()).ok());
}

TEST(TaughtPlace, APlacePxOutsideTheImagesIsRefusedOnTheFirstFrame) {
  // Within the contract's range, but outside the 640 × 480 views: the visual servo, which knows
  // its cameras' images, refuses it on frame 0, before the finger moves.
  rhecs::RunResult r = rhecs::test::runPipelineFile(
      "sim_pick_place_taught.yaml", {taughtFile(""), "stages.task.params.place_px=[100, 200, 700, 240]"});
  EXPECT_EQ(r.status, rhecs::RunStatus::Failed);
  EXPECT_NE(r.error.find("stage 'control' (control.visual_servo) failed on frame 0: the taught place: (100.0, 200.0) "
                         "(700.0, 240.0) px lie outside the cameras' images"), std::string::npos) << r.error;
}

TEST(TaughtPlace, ABadPlaceFileIsRefusedWithItsLine) {
  const std::string path = std::string(::testing::TempDir()) + "/bad_place_" + std::to_string(::getpid()) + ".yaml";
  std::ofstream(path) << "feature: object_marker\npixel_px: [100, 200, 700, 240]\nframes: 60\nimage_size_px: [640, 480]\n";
  rhecs::RunResult r = rhecs::test::runPipelineFile("sim_pick_place_taught.yaml", {taughtFile(path)});
  EXPECT_EQ(r.status, rhecs::RunStatus::Failed);
  EXPECT_NE(r.error.find(path + ":2:11: pixel_px: outside the 640x480 image"), std::string::npos) << r.error;
}

TEST(TaughtPlace, TheModelBasedControllerRefusesATaughtPlaceAtOnce) {
  // It has no rig of its own to triangulate the taught pixels with (the graph triangulates its
  // points upstream): it says so on the first frame, naming the stage, and never commands.
  rhecs::RunResult r = rhecs::test::runPipelineFile("sim_pick_place_model_based.yaml",
                                                    {level("none"), taughtFile(teachPlace()),
                                                     "stages.record.params.csv=" + std::string(::testing::TempDir()) +
                                                         "/mb_taught_" + std::to_string(::getpid()) + ".csv"});
  EXPECT_EQ(r.status, rhecs::RunStatus::Failed);
  EXPECT_NE(r.error.find("stage 'control' (control.model_based) failed on frame 0: the task gives its place goal as image "
                         "coordinates"), std::string::npos) << r.error;
}
