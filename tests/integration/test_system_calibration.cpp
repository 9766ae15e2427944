// The system calibration (issue 14), end to end in simulation, as a user runs it:
// sim_calibrate_system.yaml records the finger's rest poses with the world believed with a large
// calibration error (and writes that belief); `rhecs calibrate system` corrects the believed
// rig and finger from the recording; sim_reach_calibrated.yaml reaches the box at the centre of
// the workspace with the corrected files, against sim_reach_model_based.yaml with the belief.
// Also: recordings the tool must refuse (a pose a camera did not see, too few poses).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include "pipeline_helpers.hpp"
#include "rhecs/domain/finger_kinematics.hpp"
#include "rhecs/domain/stereo_rig.hpp"
#include "rhecs/domain/system_calibration.hpp"
#include "scratch.hpp"

namespace fs = std::filesystem;
using rhecs::test::runPipelineFile;
using rhecs::test::slurp;
using rhecs::test::summaries;

namespace {

constexpr int kSeed = 3;
const char* kCentre = "resources.world.params.object_xy_m=[0.075, 0.0]";

fs::path scratch() { return rhecs::test::scratchDir("system_calibration"); }
std::string seed() { return "resources.world.params.seed=" + std::to_string(kSeed); }

using Result = rhecs::test::ToolResult;
Result runTool(const std::vector<std::string>& args) { return rhecs::test::runTool(scratch(), args); }

std::string lastLine(const std::string& text) {
  const std::size_t end = text.find_last_not_of('\n');
  if (end == std::string::npos) return "";
  const std::size_t start = text.rfind('\n', end);
  return text.substr(start == std::string::npos ? 0 : start + 1, end - (start == std::string::npos ? 0 : start + 1) + 1);
}

/// One recording for every test: sim_calibrate_system at kSeed, per_joint 3 (the pipeline's),
/// into scratch()/recording.
class SystemCalibration : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const std::string folder = (scratch() / "recording").string();
    fs::remove_all(folder);
    run_ = runPipelineFile("sim_calibrate_system.yaml",
                           {seed(), "stages.log.params.folder=" + folder,
                            "resources.world.params.write_belief_rig=" + folder + "/belief_rig.yaml",
                            "resources.world.params.write_belief_finger=" + folder + "/belief_finger.yaml"});
  }
  static fs::path recording() { return scratch() / "recording"; }
  static std::vector<std::string> beliefs() {
    return {"--rig", (recording() / "belief_rig.yaml").string(), "--finger", (recording() / "belief_finger.yaml").string()};
  }
  /// The recording's rows, `edit`ed, as a csv of its own.
  static fs::path editedCopy(const std::string& name, const std::function<void(std::vector<std::string>&)>& edit) {
    std::vector<std::string> lines;
    std::istringstream in(slurp(recording() / "poses.csv"));
    for (std::string l; std::getline(in, l);) lines.push_back(l);
    edit(lines);
    const fs::path dir = scratch() / name;
    fs::create_directories(dir);
    std::ofstream out(dir / "poses.csv");
    for (const std::string& l : lines) out << l << '\n';
    return dir;
  }
  static rhecs::RunResult run_;
};
rhecs::RunResult SystemCalibration::run_;

TEST_F(SystemCalibration, RecordsEveryPoseSeenByBothCameras) {
  ASSERT_EQ(run_.status, rhecs::RunStatus::Completed) << run_.error;
  auto m = summaries(run_);
  // The grid's poses the fingertip is hidden in (by the finger itself) are left out, few of them.
  EXPECT_GE(m["poses.poses_recorded"], 12);
  EXPECT_LE(m["poses.poses_unseen"], 0.25 * m["poses.poses"]);
  EXPECT_EQ(m["poses.poses_recorded"] + m["poses.poses_unseen"], m["poses.poses"]);
  EXPECT_EQ(m["log.rows"], m["poses.poses_recorded"]);
  const auto rows = rhecs::observationsFromCsv(slurp(recording() / "poses.csv"), "poses.csv");
  EXPECT_EQ(static_cast<double>(rows.size()), m["poses.poses_recorded"]);
  for (const auto& row : rows) EXPECT_TRUE(row.pixel_px[0] && row.pixel_px[1]) << row.pose;
  // The belief written is the errored one (large: links ±1 mm, offsets ±1°), not the truth.
  const rhecs::FingerKinematics belief = rhecs::loadFingerKinematics((recording() / "belief_finger.yaml").string());
  const rhecs::FingerGeometry truth;
  EXPECT_NE(belief.geometry().l3_m, truth.l3_m);
  EXPECT_NE(belief.geometry().joint_offset_rad, truth.joint_offset_rad);
  EXPECT_NO_THROW(rhecs::loadStereoRig((recording() / "belief_rig.yaml").string()));
}

TEST_F(SystemCalibration, TheCalibratedReachIsWithinAMillimetreAndTheBelievedOneIsNot) {
  ASSERT_EQ(run_.status, rhecs::RunStatus::Completed) << run_.error;
  const fs::path rig = scratch() / "calibrated_rig.yaml", finger = scratch() / "calibrated_finger.yaml";
  // --links --intrinsics: the large error is mostly the cameras'; the finger alone cannot make up
  // for it (12 px rms left without a camera parameter).
  std::vector<std::string> args = {"calibrate", "system", recording().string(), "--links", "--intrinsics"};
  for (const std::string& a : beliefs()) args.push_back(a);
  for (const std::string& a : {std::string("--out-rig"), rig.string(), std::string("--out-finger"), finger.string()}) args.push_back(a);
  const Result r = runTool(args);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  if (std::getenv("RHECS_TEST_VERBOSE")) std::printf("%s", r.out.c_str());
  ASSERT_TRUE(fs::exists(rig) && fs::exists(finger));

  auto calibrated = runPipelineFile("sim_reach_calibrated.yaml", {seed(), kCentre, "resources.rig.params.file=" + rig.string(),
                                                                 "resources.finger.params.file=" + finger.string()});
  ASSERT_EQ(calibrated.status, rhecs::RunStatus::Completed) << calibrated.error;
  auto believed = runPipelineFile("sim_reach_model_based.yaml", {seed(), kCentre, "resources.world.params.calibration_error=large"});
  ASSERT_EQ(believed.status, rhecs::RunStatus::Completed) << believed.error;
  auto after = summaries(calibrated), before = summaries(believed);
  ASSERT_TRUE(after.count("errors.reach_error_mm") && before.count("errors.reach_error_mm"));
  const double after_mm = after["errors.reach_error_mm"], before_mm = before["errors.reach_error_mm"];
  if (std::getenv("RHECS_TEST_VERBOSE")) std::printf("reach error %.3f mm believed, %.3f mm calibrated\n", before_mm, after_mm);
  EXPECT_LE(after_mm, 1.0);
  EXPECT_GT(before_mm, 2 * after_mm);
  EXPECT_GT(before_mm, 1.0);
}

// The paper's whole procedure (paper §2, §9): the cameras first, by a stereo calibration of
// rendered chessboard views (its world is the left camera's); then the finger, from a finger
// file that knows nothing of that world (its base at 0, where the simulator's room has it, about
// 1 m in front of the left camera): calibrateSystem aligns it to the triangulated tips, then
// refines it.
TEST_F(SystemCalibration, ThePapersProcedureStereoFirstThenTheFingerFromAFileThatKnowsNothingOfTheRig) {
  ASSERT_EQ(run_.status, rhecs::RunStatus::Completed) << run_.error;
  const fs::path views = scratch() / "views", stereo = scratch() / "stereo_rig.yaml";
  fs::remove_all(views);
  auto shown = runPipelineFile("sim_calibration_views.yaml", {"stages.record.params.directory=" + views.string()});
  ASSERT_EQ(shown.status, rhecs::RunStatus::Completed) << shown.error;
  std::vector<std::string> args = {"calibrate", "stereo", "--size", "9x6", "--square", "0.028", "--output", stereo.string(), "--left"};
  for (const char* side : {"left", "right"}) {
    if (std::string(side) == "right") args.push_back("--right");
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(views / side)) files.push_back(e.path().string());
    std::sort(files.begin(), files.end());
    args.insert(args.end(), files.begin(), files.end());
  }
  const Result cameras = runTool(args);
  ASSERT_EQ(cameras.exit_code, 0) << cameras.out << cameras.err;

  const fs::path rig = scratch() / "paper_rig.yaml", finger = scratch() / "paper_finger.yaml";
  const Result system = runTool({"calibrate", "system", recording().string(), "--rig", stereo.string(), "--finger",
                                 (recording() / "belief_finger.yaml").string(), "--links", "--out-rig", rig.string(),
                                 "--out-finger", finger.string()});
  ASSERT_EQ(system.exit_code, 0) << system.out << system.err;
  if (std::getenv("RHECS_TEST_VERBOSE")) std::printf("%s", system.out.c_str());
  // Found from nothing: the base is ~1 m from the left camera, where the file said 0.
  EXPECT_GT(rhecs::loadFingerKinematics(finger.string()).geometry().base_m.norm(), 0.5);

  const std::vector<std::string> files = {seed(), "resources.rig.params.file=" + rig.string(),
                                          "resources.finger.params.file=" + finger.string()};
  std::vector<std::string> reach_args = files;
  reach_args.push_back(kCentre);
  auto reach = runPipelineFile("sim_reach_calibrated.yaml", reach_args);
  ASSERT_EQ(reach.status, rhecs::RunStatus::Completed) << reach.error;
  auto place = runPipelineFile("sim_pick_place_calibrated.yaml", files);
  ASSERT_EQ(place.status, rhecs::RunStatus::Completed) << place.error;
  auto r = summaries(reach), p = summaries(place);
  if (std::getenv("RHECS_TEST_VERBOSE"))
    std::printf("reach %.3f mm, box on the pad %.3f mm\n", r["errors.reach_error_mm"], p["errors.object_on_pad_error_mm"]);
  EXPECT_LE(r["errors.reach_error_mm"], 0.5);
  EXPECT_LE(p["errors.object_on_pad_error_mm"], 0.5);  // the offset through the rig, mm off with the belief
}

TEST_F(SystemCalibration, APoseACameraDidNotSeeIsRefusedByNameAndNothingIsWritten) {
  ASSERT_EQ(run_.status, rhecs::RunStatus::Completed) << run_.error;
  const fs::path dir = editedCopy("blanked", [](std::vector<std::string>& lines) {
    ASSERT_GT(lines.size(), 5u);
    std::string& row = lines[4];  // the fourth pose: "p04,q1,q2,q3,u1,v1,u2,v2" with u1, v1 blanked
    std::vector<std::string> cells;
    std::stringstream ss(row);
    for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
    ASSERT_EQ(cells.size(), 8u) << row;
    ASSERT_EQ(cells[0], "p04");
    cells[4].clear(), cells[5].clear();
    row.clear();
    for (std::size_t i = 0; i < cells.size(); ++i) row += (i ? "," : "") + cells[i];
  });
  std::vector<std::string> args = {"calibrate", "system", dir.string()};
  for (const std::string& a : beliefs()) args.push_back(a);
  const Result r = runTool(args);
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  EXPECT_NE(lastLine(r.err).find("p04"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "rig.yaml"));
  EXPECT_FALSE(fs::exists(dir / "finger.yaml"));
}

TEST_F(SystemCalibration, TooFewPosesAreRefusedAndNothingIsWritten) {
  ASSERT_EQ(run_.status, rhecs::RunStatus::Completed) << run_.error;
  const fs::path dir = editedCopy("few", [](std::vector<std::string>& lines) { lines.resize(std::min<std::size_t>(lines.size(), 5)); });
  std::vector<std::string> args = {"calibrate", "system", (dir / "poses.csv").string()};
  for (const std::string& a : beliefs()) args.push_back(a);
  const Result r = runTool(args);
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  EXPECT_NE(lastLine(r.err).find("refused"), std::string::npos) << r.err;
  EXPECT_NE(lastLine(r.err).find(toString(rhecs::SystemCalibrationErrorCode::TooFewPoses)), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "rig.yaml"));
  EXPECT_FALSE(fs::exists(dir / "finger.yaml"));
}

TEST(SystemCalibrationPoses, APoseThatDoesNotSettleFailsTheRunNamingIt) {
  // Encoder noise far above the tolerance: the joints never read within it.
  const std::string folder = (scratch() / "unsettled").string();
  auto r = runPipelineFile("sim_calibrate_system.yaml",
                           {"stages.log.params.folder=" + folder, "resources.world.params.write_belief_rig=",
                            "resources.world.params.write_belief_finger=", "resources.world.params.encoder_noise_rad=0.01",
                            "stages.poses.params.settle_tolerance_rad=0.001", "stages.poses.params.pose_timeout_s=1"});
  EXPECT_EQ(r.status, rhecs::RunStatus::TaskFailed) << r.error;
  EXPECT_NE(r.error.find("p01"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("not recorded within 1.00 s"), std::string::npos) << r.error;
  EXPECT_EQ(summaries(r)["poses.poses_recorded"], 0);
}

TEST(SystemCalibrationPoses, APoseOutsideTheLimitsIsRefusedNamingIt) {
  auto r = runPipelineFile("sim_calibrate_system.yaml", {"stages.log.params.folder=" + (scratch() / "outside").string(),
                                                         "resources.world.params.write_belief_rig=",
                                                         "resources.world.params.write_belief_finger=",
                                                         "stages.poses.params.poses_rad=[0, 0.6, -0.9, 2.0, 0.6, -0.9]"});
  EXPECT_EQ(r.status, rhecs::RunStatus::Failed) << r.error;
  EXPECT_NE(r.error.find("pose 2"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("outside the finger's joint limits"), std::string::npos) << r.error;
}

TEST(SystemCalibrationPoses, GivenPosesAreVisitedInOrder) {
  const fs::path folder = scratch() / "given";
  auto r = runPipelineFile("sim_calibrate_system.yaml", {"stages.log.params.folder=" + folder.string(),
                                                         "resources.world.params.write_belief_rig=",
                                                         "resources.world.params.write_belief_finger=",
                                                         "stages.poses.params.poses_rad=[0, 0.6, -0.9, 0.3, 0.2, -0.5]",
                                                         "stages.poses.params.min_poses=2"});
  ASSERT_EQ(r.status, rhecs::RunStatus::Completed) << r.error;
  const auto rows = rhecs::observationsFromCsv(slurp(folder / "poses.csv"), "poses.csv");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].pose, "p01");
  EXPECT_NEAR((rows[0].joints_rad - Eigen::Vector3d(0, 0.6, -0.9)).norm(), 0, 0.002 * std::sqrt(3.0));
  EXPECT_NEAR((rows[1].joints_rad - Eigen::Vector3d(0.3, 0.2, -0.5)).norm(), 0, 0.002 * std::sqrt(3.0));
}

TEST(SystemCalibrationPoses, FewerPosesThanMinPosesFailTheRun) {
  auto r = runPipelineFile("sim_calibrate_system.yaml", {"stages.log.params.folder=" + (scratch() / "two").string(),
                                                         "resources.world.params.write_belief_rig=",
                                                         "resources.world.params.write_belief_finger=",
                                                         "stages.poses.params.poses_rad=[0, 0.6, -0.9, 0.3, 0.2, -0.5]"});
  EXPECT_EQ(r.status, rhecs::RunStatus::TaskFailed) << r.error;
  EXPECT_NE(r.error.find("2 of the 2 poses recorded"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("min_poses 8"), std::string::npos) << r.error;
}

TEST(SystemCalibrationPipelines, TheCalibratedReachIsTheModelBasedOneWithFiles) {
  // sim_reach_calibrated.yaml is a copy: its stages and run must stay those of
  // sim_reach_model_based.yaml but for the rig and finger they take.
  auto stagesOf = [](const std::string& file) {
    const std::string text = slurp(fs::path(RHECS_SOURCE_DIR) / "pipelines" / file);
    const std::size_t from = text.find("\nstages:");
    return from == std::string::npos ? std::string() : text.substr(from);
  };
  std::string model_based = stagesOf("sim_reach_model_based.yaml");
  ASSERT_FALSE(model_based.empty());
  for (const auto& [from, to] : {std::pair<std::string, std::string>{"rig: world", "rig: rig"}, {"finger: world", "finger: finger"}})
    for (std::size_t at = model_based.find(from); at != std::string::npos; at = model_based.find(from, at + to.size()))
      model_based.replace(at, from.size(), to);
  EXPECT_EQ(stagesOf("sim_reach_calibrated.yaml"), model_based);
}

TEST(SystemCalibrationTool, AMissingRecordingIsNamed) {
  const Result r = runTool({"calibrate", "system", (scratch() / "nowhere").string(), "--rig", "rig.yaml", "--finger", "finger.yaml"});
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  EXPECT_NE(lastLine(r.err).find("nowhere"), std::string::npos) << r.err;
}

}  // namespace
