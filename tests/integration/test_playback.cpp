// Recording and playback (io.stereo_recorder → io.playback): what is replayed is exactly what
// the live run's stages were handed, on the simulated clock frame by frame and on the realtime
// clock paced by the recorded stamps; a replay of sim_track gives the live run's features bit for
// bit and its errors; a recording that cannot be replayed fails the run at start, saying why.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>

#include "pipeline_helpers.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace fs = std::filesystem;
using rhecs::RunResult;
using rhecs::RunStatus;

namespace {

const fs::path kScratch = fs::temp_directory_path() / ("rhecs_playback_" + std::to_string(::getpid()));

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
void spit(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

/// What a test.capture stage was handed on one frame, and when.
struct Captured {
  std::uint64_t index = 0;
  std::optional<rhecs::StereoImages> images;
  std::optional<rhecs::GroundTruth> truth;
  std::optional<rhecs::JointState> joints;
  std::chrono::steady_clock::time_point arrived;
};
std::mutex captured_mutex;
std::map<std::string, std::vector<Captured>> captured;  // by stage name

/// A sink that keeps every packet it is handed: the live run's packets are the truth a replay's
/// must equal.
class Capture : public rhecs::Stage {
 public:
  static rhecs::StageContract contract() {
    return rhecs::StageContract("test.capture", "Keeps what it is handed, for the test.")
        .input<rhecs::StereoImages>("images", "views")
        .optionalInput<rhecs::GroundTruth>("truth", "truth")
        .optionalInput<rhecs::JointState>("joints", "joints")
        .evaluation();
  }
  explicit Capture(const rhecs::Config& c) : name_(c.name()) {
    std::lock_guard lock(captured_mutex);
    captured[name_].clear();
  }
  void process(rhecs::Frame& f) override {
    Captured c;
    c.arrived = std::chrono::steady_clock::now();
    c.index = f.index();
    if (auto* p = f.tryIn<rhecs::StereoImages>("images")) c.images = *p;
    if (auto* p = f.tryIn<rhecs::GroundTruth>("truth")) c.truth = *p;
    if (auto* p = f.tryIn<rhecs::JointState>("joints")) c.joints = *p;
    std::lock_guard lock(captured_mutex);
    captured[name_].push_back(std::move(c));
  }

 private:
  std::string name_;
};

rhecs::Registry& registry() {
  static rhecs::Registry r;
  static bool loaded = [] {
    EXPECT_EQ(r.loadPlugins({RHECS_PLUGIN_DIR}).problemCount(), 0u);
    r.addStage<Capture>();
    return true;
  }();
  (void)loaded;
  return r;
}

std::chrono::steady_clock::time_point run_started;  // just before the last runText's engine started

RunResult runText(const std::string& yaml, const std::vector<std::string>& overrides = {}) {
  auto l = rhecs::loadPipelineText(yaml, "test.yaml", registry(), overrides);
  EXPECT_TRUE(l.ok()) << (l.errors.empty() ? "" : l.errors[0].str());
  if (!l.ok()) return {};
  rhecs::Engine engine(*l.pipeline, rhecs::EngineOptions{nullptr, rhecs::LogLevel::Warn});
  run_started = std::chrono::steady_clock::now();
  return engine.run();
}

/// The recordings are tens of MB: gone when the tests are.
class RemoveScratch : public ::testing::Environment {
 public:
  void TearDown() override { fs::remove_all(kScratch); }
};
const auto* const remove_scratch = ::testing::AddGlobalTestEnvironment(new RemoveScratch);
RunResult runFile(const std::string& file, const std::vector<std::string>& overrides) {
  auto l = rhecs::loadPipelineFile(std::string(RHECS_SOURCE_DIR) + "/pipelines/" + file, registry(), overrides);
  EXPECT_TRUE(l.ok()) << (l.errors.empty() ? "" : l.errors[0].str());
  if (!l.ok()) return {};
  rhecs::Engine engine(*l.pipeline, rhecs::EngineOptions{nullptr, rhecs::LogLevel::Warn});
  return engine.run();
}

/// A live simulated run that records into `dir` and captures what the recorder is handed:
/// the finger moves (the script), the encoders are noisy (the joints are no round numbers).
RunResult recordLive(const fs::path& dir, const std::string& mode, int frames, int every_n, double rate_hz = 60) {
  fs::remove_all(dir);
  const std::string yaml = R"(
name: live
resources:
  world: { type: sim.world, params: { seed: 3, encoder_noise_rad: 0.002 } }
stages:
  cameras:  { type: sim.stereo_camera, params: { world: world, mode: )" + mode + R"(, antialias: 1 } }
  encoders: { type: sim.encoders, in: { images: cameras.images }, params: { world: world } }
  script:   { type: sim.joint_script, in: { images: cameras.images }, params: { segment_s: 0.2 } }
  hand:     { type: sim.hand, in: { command: script.command }, params: { world: world } }
  record:   { type: io.stereo_recorder, in: { images: cameras.images, truth: cameras.truth, joints: encoders.joints },
              params: { directory: ")" + dir.string() + R"(", every_n: )" + std::to_string(every_n) + R"( } }
  live:     { type: test.capture, in: { images: cameras.images, truth: cameras.truth, joints: encoders.joints } }
run: { frames: )" + std::to_string(frames) + ", max_in_flight: 1, clock: simulated, rate_hz: " + std::to_string(rate_hz) + " }\n";
  return runText(yaml);
}

/// io.playback of `dir` into a capture named `replay`.
RunResult replay(const fs::path& dir, const std::vector<std::string>& overrides = {}) {
  const std::string yaml = R"(
name: replay
stages:
  play:   { type: io.playback, params: { directory: ")" + dir.string() + R"(" } }
  replay: { type: test.capture, in: { images: play.images, truth: play.truth, joints: play.joints } }
run: { frames: 0, max_in_flight: 1, clock: simulated, rate_hz: 60 }
)";
  return runText(yaml, overrides);
}

void expectSameImages(const rhecs::StereoImages& live, const rhecs::StereoImages& played, std::uint64_t frame) {
  for (int i = 0; i < 2; ++i) {
    SCOPED_TRACE("frame " + std::to_string(frame) + ", view " + std::to_string(i));
    EXPECT_EQ(played.view[i].width, live.view[i].width);
    EXPECT_EQ(played.view[i].height, live.view[i].height);
    EXPECT_EQ(played.view[i].channels, live.view[i].channels);
    EXPECT_TRUE(played.view[i].pixels == live.view[i].pixels);
    EXPECT_EQ(played.view[i].stamp_s, live.view[i].stamp_s);  // exact: the recorded double
  }
}

void expectSameTruth(const rhecs::GroundTruth& live, const rhecs::GroundTruth& played) {
  EXPECT_EQ(played.time_s, live.time_s);
  EXPECT_EQ(played.joints_rad, live.joints_rad);
  ASSERT_EQ(played.features.size(), live.features.size());
  for (std::size_t k = 0; k < live.features.size(); ++k) {
    const auto &a = live.features[k], &b = played.features[k];
    EXPECT_EQ(b.name, a.name);
    EXPECT_EQ(b.world_m, a.world_m) << a.name;
    for (int i = 0; i < 2; ++i) {
      EXPECT_EQ(b.pixel[i], a.pixel[i]) << a.name;
      EXPECT_EQ(b.visible[i], a.visible[i]) << a.name;
    }
  }
}

void expectSameJoints(const rhecs::JointState& live, const rhecs::JointState& played) {
  EXPECT_EQ(played.position_rad, live.position_rad);
  EXPECT_EQ(played.velocity_rad_s, live.velocity_rad_s);
  EXPECT_EQ(played.grasping, live.grasping);
}

std::map<std::string, double> errorsOf(const RunResult& r) {
  std::map<std::string, double> m;
  for (const auto& [k, v] : rhecs::test::summaries(r))
    if (k.rfind("errors.", 0) == 0) m[k] = v;
  return m;
}

}  // namespace

TEST(Playback, ReplaysExactlyWhatWasRecordedGreyAndBgr) {
  for (const std::string mode : {"grey", "bgr"}) {
    SCOPED_TRACE(mode);
    const fs::path dir = kScratch / ("round_trip_" + mode);
    ASSERT_EQ(recordLive(dir, mode, 8, 1).status, RunStatus::Completed);
    const RunResult r = replay(dir);
    ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
    const auto& live = captured["live"];
    const auto& played = captured["replay"];
    ASSERT_EQ(live.size(), 8u);
    ASSERT_EQ(played.size(), 8u);  // every recorded frame, and then the run ended
    EXPECT_EQ(r.stats.frames, 8u);
    for (std::size_t k = 0; k < live.size(); ++k) {
      ASSERT_TRUE(played[k].images && played[k].truth && played[k].joints) << "frame " << k;
      EXPECT_EQ(played[k].index, live[k].index);
      expectSameImages(*live[k].images, *played[k].images, k);
      expectSameTruth(*live[k].truth, *played[k].truth);
      expectSameJoints(*live[k].joints, *played[k].joints);
    }
    EXPECT_EQ(live[3].images->view[0].channels, mode == "bgr" ? 3 : 1);
    EXPECT_NE(live[7].truth->joints_rad, live[0].truth->joints_rad);  // the finger moved: frames differ
  }
}

TEST(Playback, EveryNthFrameRecordedIsReplayedWithItsOwnTruthAndJoints) {
  const fs::path dir = kScratch / "every_3";
  ASSERT_EQ(recordLive(dir, "grey", 9, 3).status, RunStatus::Completed);
  ASSERT_EQ(replay(dir).status, RunStatus::Completed);
  const auto& live = captured["live"];
  const auto& played = captured["replay"];
  ASSERT_EQ(played.size(), 3u);  // frames 0, 3, 6
  for (std::size_t k = 0; k < played.size(); ++k) {
    const Captured& l = live[3 * k];
    expectSameImages(*l.images, *played[k].images, l.index);
    expectSameTruth(*l.truth, *played[k].truth);
    expectSameJoints(*l.joints, *played[k].joints);
  }
}

TEST(Playback, ARecordingWithoutTruthOrJointsReplaysTheImagesOnly) {
  const fs::path dir = kScratch / "images_only";
  ASSERT_EQ(recordLive(dir, "grey", 3, 1).status, RunStatus::Completed);
  fs::remove(dir / "truth.csv");  // as if recorded from a source without truth
  spit(dir / "joints.csv", "frame,time_s,q1_rad,q2_rad,q3_rad,dq1_rad_s,dq2_rad_s,dq3_rad_s,grasping\n");  // header only
  ASSERT_EQ(replay(dir).status, RunStatus::Completed);
  const auto& played = captured["replay"];
  ASSERT_EQ(played.size(), 3u);
  for (const Captured& c : played) {
    EXPECT_TRUE(c.images);
    EXPECT_FALSE(c.truth);
    EXPECT_FALSE(c.joints);
  }
}

TEST(Playback, ReplayingSimTrackGivesTheLiveRunsFeaturesBitForBitAndItsErrors) {
  const fs::path dir = kScratch / "sim_track", live_csv = dir / "features.csv";
  fs::remove_all(dir);
  const std::string frames = "run.frames=120";
  const RunResult live = runFile("sim_track_record.yaml", {frames, "stages.record.params.directory=" + dir.string(),
                                                           "stages.log.params.csv=" + live_csv.string()});
  ASSERT_EQ(live.status, RunStatus::Completed) << live.error;
  // The recording pipeline's perception is sim_track's: the plain sim_track run errs the same.
  const RunResult plain = rhecs::test::runPipelineFile("sim_track.yaml", {frames});
  ASSERT_EQ(plain.status, RunStatus::Completed) << plain.error;
  EXPECT_EQ(errorsOf(plain), errorsOf(live));

  auto replayOnce = [&](const fs::path& csv) {
    return runFile("replay_track.yaml", {"stages.play.params.directory=" + dir.string(), "stages.log.params.csv=" + csv.string()});
  };
  const RunResult replayed = replayOnce(kScratch / "replay_a.csv");
  ASSERT_EQ(replayed.status, RunStatus::Completed) << replayed.error;
  EXPECT_EQ(replayed.stats.frames, 120u);  // run.frames 0: the recording's end ended it
  // Every number of every feature and point, frame by frame, as the live run found it (the CSV
  // holds the shortest decimal of each double: equal text is equal bits).
  const std::string live_features = slurp(live_csv);
  EXPECT_EQ(std::count(live_features.begin(), live_features.end(), '\n'), 1 + 120 * 2);  // header, 2 features a frame
  EXPECT_EQ(slurp(kScratch / "replay_a.csv"), live_features);
  // The same errors against the recorded truth as the live run had against its truth, exactly.
  const auto errors = errorsOf(replayed);
  EXPECT_EQ(errors, errorsOf(live));
  EXPECT_GT(errors.at("errors.fingertip.cam1.detected"), 0.9);  // the comparison is about something
}

TEST(Playback, ReplayingThePickAndPlaceGivesTheLiveTargetsAndCommandsBitForBit) {
  // The first 150 frames (the approach, and the reach begun): what bench_loop times, checked.
  // The task is left unfinished in both runs (run.frames), a failed task by design.
  const fs::path dir = kScratch / "sim_pick_place";
  fs::remove_all(dir);
  const RunResult live = runFile("sim_pick_place_record.yaml", {"run.frames=150", "stages.record.params.directory=" + dir.string(),
                                                                "stages.log.params.csv=" + (dir / "live.csv").string()});
  ASSERT_EQ(live.status, RunStatus::TaskFailed) << live.error;
  for (const bool preload : {true, false}) {
    SCOPED_TRACE(preload ? "preload" : "decoded as played");
    const fs::path csv = dir / (preload ? "replay_preload.csv" : "replay.csv");
    const RunResult replayed = runFile("replay_pick_place.yaml", {"stages.play.params.directory=" + dir.string(),
                                                                 "stages.play.params.preload=" + std::string(preload ? "true" : "false"),
                                                                 "stages.log.params.csv=" + csv.string()});
    ASSERT_EQ(replayed.status, RunStatus::TaskFailed) << replayed.error;  // the recording ends before the task
    EXPECT_EQ(replayed.stats.frames, 150u);
    const std::string log = slurp(dir / "live.csv");
    EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 1 + 150);
    EXPECT_NE(log.find(",reach,"), std::string::npos) << "the task began the reach";
    EXPECT_EQ(slurp(csv), log);
  }
}

TEST(Playback, ReplayIsDeterministic) {
  const fs::path dir = kScratch / "determinism";
  ASSERT_EQ(recordLive(dir, "grey", 20, 1).status, RunStatus::Completed);
  std::vector<std::string> runs[2];
  for (auto& run : runs) {
    const fs::path csv = kScratch / "determinism.csv";
    fs::remove(csv);
    const RunResult r = runFile("replay_track.yaml", {"stages.play.params.directory=" + dir.string(), "stages.log.params.csv=" + csv.string(),
                                                      "run.max_in_flight=4"});
    ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
    run.push_back(slurp(csv));
    for (const auto& [k, v] : errorsOf(r)) run.push_back(k + "=" + rhecs::formatted("%a", v));
  }
  EXPECT_GT(runs[0].size(), 1u);
  EXPECT_EQ(runs[0], runs[1]);
}

TEST(Playback, RealtimeIsPacedByTheRecordedStampsAndSkipsRatherThanQueues) {
  // 30 frames recorded at 20 Hz (a span of 1.45 s), replayed on a 100 Hz realtime clock.
  const fs::path dir = kScratch / "realtime";
  ASSERT_EQ(recordLive(dir, "grey", 30, 1, 20).status, RunStatus::Completed);
  const double span_s = 29 / 20.0;
  const RunResult r = replay(dir, {"run.clock=realtime", "run.rate_hz=100"});
  ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
  const auto s = rhecs::test::summaries(r);
  const auto& played = captured["replay"];
  const auto& live = captured["live"];
  // Every recorded frame was either played or skipped, none twice; the last one is always played.
  EXPECT_EQ(s.at("play.frames_played") + s.at("play.frames_skipped"), 30);
  EXPECT_EQ(s.at("play.frames_played"), static_cast<double>(played.size()));
  ASSERT_FALSE(played.empty());
  EXPECT_EQ(played.back().images->view[0].stamp_s, live.back().images->view[0].stamp_s);
  EXPECT_GT(s.at("play.idle_ticks"), 0);  // 100 Hz ticks, 20 Hz frames: most ticks have nothing new
  // Never early: the first tick comes after the run started, so a frame due `offset` after it
  // arrives no sooner than that after the start (no tolerance needed); the stamps are the
  // recorded ones, rising.
  const double first_stamp_s = played.front().images->view[0].stamp_s;
  for (std::size_t k = 1; k < played.size(); ++k) {
    const double offset_s = played[k].images->view[0].stamp_s - first_stamp_s;
    const double arrived_s = std::chrono::duration<double>(played[k].arrived - run_started).count();
    EXPECT_GE(arrived_s, offset_s) << "frame " << k;
    EXPECT_GT(played[k].images->view[0].stamp_s, played[k - 1].images->view[0].stamp_s);
  }
  // It lasts as long as the recording: not less (it is paced), and not much more (even on a
  // loaded machine the replay skips rather than falls behind).
  EXPECT_GE(r.stats.wall_s, span_s);
  EXPECT_LT(r.stats.wall_s, span_s + 2.0);
}

TEST(Playback, AFolderThatIsMissingFailsTheRunAtStartNamingStageAndPath) {
  const fs::path dir = kScratch / "no_such_recording";
  const RunResult r = replay(dir);
  ASSERT_EQ(r.status, RunStatus::Failed);
  EXPECT_EQ(r.stats.frames, 0u);
  EXPECT_NE(r.error.find("stage 'play' (io.playback) failed to start: cannot open the recording '" + dir.string() +
                         "': no such folder"),
            std::string::npos)
      << r.error;
}

TEST(Playback, AnImageMissingMidRecordingFailsTheRunAtStartNamingFrameAndFile) {
  const fs::path dir = kScratch / "missing_image";
  ASSERT_EQ(recordLive(dir, "grey", 6, 1).status, RunStatus::Completed);
  fs::remove(dir / "right" / "000003.png");
  const RunResult r = replay(dir);
  ASSERT_EQ(r.status, RunStatus::Failed);
  EXPECT_EQ(r.stats.frames, 0u);  // before any frame: a replay that cannot finish does not begin
  EXPECT_NE(r.error.find("stage 'play' (io.playback) failed to start: recorded frame 3: the image '" +
                         (dir / "right" / "000003.png").string() + "' is missing"),
            std::string::npos)
      << r.error;
}

TEST(Playback, AnImageThatIsNoImageFailsOnItsFrameNamingTheFile) {
  const fs::path dir = kScratch / "garbled_image";
  ASSERT_EQ(recordLive(dir, "grey", 6, 1).status, RunStatus::Completed);
  spit(dir / "left" / "000004.png", "not a png");
  const RunResult r = replay(dir);
  ASSERT_EQ(r.status, RunStatus::Failed);
  EXPECT_NE(r.error.find("stage 'play' (io.playback) failed on frame 4: recorded frame 4: cannot read the image '" +
                         (dir / "left" / "000004.png").string() + "': not a PNG"),
            std::string::npos)
      << r.error;
}

TEST(Playback, ABadRowFailsTheRunAtStartNamingFileAndLine) {
  const fs::path dir = kScratch / "bad_rows";
  ASSERT_EQ(recordLive(dir, "grey", 4, 1).status, RunStatus::Completed);
  const std::string frames = slurp(dir / "frames.csv"), truth = slurp(dir / "truth.csv");
  const std::string frames_csv = (dir / "frames.csv").string(), truth_csv = (dir / "truth.csv").string();
  struct Case {
    std::string file, text, error;
  };
  const std::vector<Case> cases = {
      // Truncated: the last row cut in the middle (a copy that stopped short).
      {frames_csv, frames.substr(0, frames.size() - 10), frames_csv + ":5: the row is cut short (no line end)"},
      // A row with a field missing.
      {frames_csv, std::string(frames).replace(frames.find("left/000002.png,"), 16, ""),
       frames_csv + ":4: the row has 5 fields; expected 6 (frame,time_s,stamp1_s,stamp2_s,left,right)"},
      // A number that is none.
      {frames_csv, std::string(frames).replace(frames.find("\n1,") + 3, 1, "x"), frames_csv + ":3: time_s is 'x"},
      // Frames out of order.
      {frames_csv, std::string(frames).replace(frames.find("\n2,"), 3, "\n0,"), frames_csv + ":4: frame 0 does not follow frame 1"},
      {truth_csv, std::string(truth).replace(truth.find(",fingertip,") + 11, 1, "?"), truth_csv + ":2: x_m is '?"},
      {frames_csv, "frame,time,left,right\n", frames_csv + ":1: the header is 'frame,time,left,right'; expected 'frame,time_s"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.error);
    spit(c.file, c.text);
    const RunResult r = replay(dir);
    ASSERT_EQ(r.status, RunStatus::Failed);
    EXPECT_NE(r.error.find("stage 'play' (io.playback) failed to start: " + c.error), std::string::npos) << r.error;
    spit(dir / "frames.csv", frames);
    spit(dir / "truth.csv", truth);
  }
  ASSERT_EQ(replay(dir).status, RunStatus::Completed);  // restored: the cases were the only faults
}

TEST(Playback, ARecordingThatDidNotEndCleanlySaysSo) {
  const fs::path dir = kScratch / "partial";
  ASSERT_EQ(recordLive(dir, "grey", 2, 1).status, RunStatus::Completed);
  fs::rename(dir / "frames.csv", dir / "frames.csv.partial");  // what a killed recording leaves
  const RunResult r = replay(dir);
  ASSERT_EQ(r.status, RunStatus::Failed);
  EXPECT_NE(r.error.find("cannot read '" + (dir / "frames.csv").string() + "': no such file; '" + (dir / "frames.csv.partial").string() +
                         "' is there: the recording run did not end cleanly"),
            std::string::npos)
      << r.error;
}

TEST(Playback, TheToolReplaysToTheEndOfTheRecordingAndExitsZero) {
  const fs::path dir = kScratch / "tool";
  ASSERT_EQ(recordLive(dir, "grey", 7, 1).status, RunStatus::Completed);
  const fs::path stats = kScratch / "tool_stats.json";
  const std::string command = std::string(RHECS_BINARY) + " run " + RHECS_SOURCE_DIR + "/pipelines/replay_track.yaml --quiet --set stages.play.params.directory=" +
                              dir.string() + " --set stages.log.params.csv=" + (kScratch / "tool.csv").string() +
                              " --stats " + stats.string() + " > /dev/null 2>&1";
  const int status = std::system(command.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
  const auto j = nlohmann::json::parse(slurp(stats));
  EXPECT_EQ(j.at("status"), "completed");
  EXPECT_EQ(j.at("frames"), 7);
}
