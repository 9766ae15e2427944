// The camera stages in pipelines: camera_view on a real sequence (visp-images-data's mire-2),
// a stereo pair of sequences with a frame missing, the source clock pacing a file by its stamps,
// and the faults: a camera that cannot open, and one that stops delivering (every device is then
// stopped safely).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "rhecs/domain/stereo_rig.hpp"
#include "pipeline_helpers.hpp"
#include "probe.hpp"

namespace fs = std::filesystem;
using namespace rhecs;

namespace {

const std::string kMire = "/usr/share/visp-images-data/ViSP-images/mire-2/image.%04d.pgm";

fs::path freshDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("rhecs_camera_pipelines_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

/// The project's plugins and the test plugin (test.device records safeStop in the probe).
Registry& withTestPlugins() {
  static Registry r;
  static bool loaded = [] {
    EXPECT_EQ(r.loadPlugins({RHECS_PLUGIN_DIR, RHECS_TEST_PLUGIN_DIR}).problemCount(), 0u);
    return true;
  }();
  (void)loaded;
  return r;
}

RunResult runText(const std::string& yaml) {
  auto l = loadPipelineText(yaml, "test.yaml", withTestPlugins());
  EXPECT_TRUE(l.ok()) << (l.errors.empty() ? "" : l.errors[0].str());
  if (!l.ok()) return {};
  Engine engine(*l.pipeline, EngineOptions{nullptr, LogLevel::Warn});
  return engine.run();
}

/// Whether visp-images-data is installed; on CI (which installs it) its absence is a failure.
bool haveMire() {
  if (fs::exists(fs::path(kMire).parent_path())) return true;
  if (std::getenv("CI")) ADD_FAILURE() << "visp-images-data is missing: .ci/deps installs it";
  return false;
}

bool sameImage(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

}  // namespace

TEST(CameraView, ShowsTheRealMire2SequenceFrameByFrameInAPreviewAViewerCanRead) {
  if (!haveMire()) GTEST_SKIP() << "visp-images-data is not installed";
  const fs::path d = freshDir("view");
  const RunResult r = test::runPipelineFile(
      "camera_view.yaml", {"stages.camera.params.uri=\"" + kMire + "\"", "stages.camera.params.sequence_fps=1000",
                           "stages.preview.params.file=" + (d / "preview.png").string(), "stages.preview.params.rate_hz=100"});
  ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
  const auto s = test::summaries(r);
  // The source clock delivers the newest frame; at 1000 frames/s a slow machine skips some.
  EXPECT_EQ(s.at("camera.frames_delivered") + s.at("camera.frames_skipped"), 501);
  EXPECT_GE(s.at("preview.previews_written"), 1);
  // The preview is one of the sequence's frames, bit for bit, as OpenCV reads it.
  const cv::Mat shown = cv::imread((d / "preview.png").string(), cv::IMREAD_UNCHANGED);
  bool found = false;
  for (int n = 1; n <= 501 && !found; ++n) found = sameImage(shown, cv::imread(cv::format(kMire.c_str(), n), cv::IMREAD_GRAYSCALE));
  EXPECT_TRUE(found);
  fs::remove_all(d);
}

TEST(CameraView, RecordsEveryFrameOfACameraLosslesslyWithItsStampsForPlayback) {
  if (!haveMire()) GTEST_SKIP() << "visp-images-data is not installed";
  const fs::path d = freshDir("record");
  // The simulated clock: every frame in order, so every frame is recorded.
  const RunResult r = test::runPipelineFile(
      "camera_view.yaml", {"stages.camera.params.uri=\"" + kMire + "\"", "run.clock=simulated", "stages.camera.params.sequence_fps=25",
                           "stages.preview.params.file=" + (d / "preview.png").string(),
                           "stages.record.params.directory=" + (d / "rec").string()});
  ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
  EXPECT_EQ(test::summaries(r).at("record.frames_written"), 501);
  for (int n : {1, 2, 250, 501}) {  // frame n-1 holds image n, bit for bit, stamped n / 25 s
    const cv::Mat recorded = cv::imread((d / cv::format("rec/left/%06d.png", n - 1)).string(), cv::IMREAD_UNCHANGED);
    EXPECT_TRUE(sameImage(recorded, cv::imread(cv::format(kMire.c_str(), n), cv::IMREAD_GRAYSCALE))) << n;
  }
  // io.playback replays it as one camera, every frame, each with its stamp.
  const RunResult replay = runText("stages:\n  play: { type: io.playback, params: { directory: " + (d / "rec").string() +
                                   " } }\n  show: { type: io.preview, in: { image: play.image }, params: { file: " +
                                   (d / "replay.png").string() + " } }\nrun: { frames: 0 }\n");
  ASSERT_EQ(replay.status, RunStatus::Completed) << replay.error;
  EXPECT_EQ(test::summaries(replay).at("play.frames_played"), 501);
  std::ifstream frames(d / "rec/frames.csv");
  std::string header, row;
  std::getline(frames, header);
  std::getline(frames, row);
  EXPECT_EQ(row.substr(0, 2), "0,");
  EXPECT_NE(row.find(",0.04,,left/000000.png,"), std::string::npos) << row;  // image 1 at 1/25 s
  fs::remove_all(d);
}

TEST(CameraStereo, PairsTwoSequencesAndReportsTheFrameWithoutAPartnerInTheSummary) {
  const fs::path d = freshDir("stereo");
  fs::create_directories(d / "left");
  fs::create_directories(d / "right");
  for (int n = 0; n < 8; ++n) {
    cv::imwrite((d / cv::format("left/%02d.png", n)).string(), cv::Mat(20, 30, CV_8UC1, cv::Scalar(n)));
    if (n != 5) cv::imwrite((d / cv::format("right/%02d.png", n)).string(), cv::Mat(20, 30, CV_8UC1, cv::Scalar(100 + n)));
  }
  const RunResult r = runText("stages:\n  cams: { type: camera.stereo, params: { left: \"" + (d / "left/%02d.png").string() +
                              "\", right: \"" + (d / "right/%02d.png").string() + "\" } }\n"
                              "  show: { type: io.preview, in: { images: cams.images }, params: { file: " +
                              (d / "p.png").string() + " } }\nrun: { frames: 0 }\n");
  ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
  const auto s = test::summaries(r);
  EXPECT_EQ(s.at("cams.frames_delivered"), 7);
  EXPECT_EQ(s.at("cams.unpaired_left"), 1);  // left 05: right 05 is missing
  EXPECT_EQ(s.at("cams.unpaired_right"), 0);
  EXPECT_EQ(r.stats.frames, 7u);
  fs::remove_all(d);
}

namespace {
std::vector<std::vector<std::string>> readCsv(const fs::path& path) {
  std::ifstream in(path);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  std::getline(in, line);  // the header
  while (std::getline(in, line)) {
    std::vector<std::string> fields;
    std::stringstream ss(line);
    for (std::string f; std::getline(ss, f, ',');) fields.push_back(f);
    if (!line.empty() && line.back() == ',') fields.emplace_back();
    rows.push_back(fields);
  }
  return rows;
}
}  // namespace

TEST(StereoTrack, TriangulatesTwoRecordedCamerasThroughTheCalibrationFileToTheSimulatorsTruth) {
  const fs::path d = freshDir("stereo_track");
  // sim_view records every 6th of 240 frames (60 Hz) as left/NNNNNN.png, right/NNNNNN.png, and
  // the truth of every frame.
  const RunResult rec = test::runPipelineFile("sim_view.yaml", {"stages.record.params.directory=" + (d / "rec").string()});
  ASSERT_EQ(rec.status, RunStatus::Completed) << rec.error;
  const RunResult r = test::runPipelineFile(
      "stereo_track.yaml", {"stages.cameras.params.left=\"" + (d / "rec/left/%06d.png").string() + "\"",
                            "stages.cameras.params.right=\"" + (d / "rec/right/%06d.png").string() + "\"",
                            "stages.log.params.csv=" + (d / "features.csv").string(),
                            "resources.rig.params.file=" RHECS_SOURCE_DIR "/pipelines/calibration/default_rig.yaml"});
  ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
  EXPECT_EQ(test::summaries(r).at("cameras.frames_delivered"), 40);
  std::map<std::pair<int, std::string>, Eigen::Vector3d> truth;  // (recorded frame, feature) → world_m
  for (const auto& row : readCsv(d / "rec/truth.csv"))
    truth[{std::stoi(row[0]), row[2]}] = {std::stod(row[3]), std::stod(row[4]), std::stod(row[5])};
  std::map<std::string, std::vector<double>> errors_mm;
  for (const auto& row : readCsv(d / "features.csv")) {
    if (row[14] != "1") continue;  // not triangulated
    const Eigen::Vector3d p(std::stod(row[11]), std::stod(row[12]), std::stod(row[13]));
    // The pipeline's frame k is the image sequence's k-th file: recorded frame 6k.
    errors_mm[row[2]].push_back((p - truth.at({6 * std::stoi(row[0]), row[2]})).norm() * 1e3);
  }
  for (const char* feature : {"fingertip", "object_marker"}) {
    const std::vector<double>& e = errors_mm[feature];
    ASSERT_GE(e.size(), 30u) << feature;
    double sum2 = 0;
    for (double x : e) sum2 += x * x;
    // README (Perception): 0.1 mm RMS at the fingertip, 0.02 mm at the marker, σ = 2.
    EXPECT_LT(std::sqrt(sum2 / static_cast<double>(e.size())), 0.5) << feature;
    EXPECT_LT(*std::max_element(e.begin(), e.end()), 2.0) << feature;
  }
  fs::remove_all(d);
}

namespace {
/// stereo_track over the recording in `d`/rec through `rig_file`, undistorted by `undistort`
/// (a stage type): the triangulated points by (frame, feature).
std::map<std::pair<int, std::string>, Eigen::Vector3d> stereoTrackPoints(const fs::path& d, const std::string& rig_file,
                                                                          const std::string& undistort) {
  const RunResult r = test::runPipelineFile(
      "stereo_track.yaml", {"stages.cameras.params.left=\"" + (d / "rec/left/%06d.png").string() + "\"",
                            "stages.cameras.params.right=\"" + (d / "rec/right/%06d.png").string() + "\"",
                            "stages.log.params.csv=" + (d / "features.csv").string(), "resources.rig.params.file=" + rig_file,
                            "stages.undistort.type=" + undistort});
  EXPECT_EQ(r.status, RunStatus::Completed) << r.error;
  std::map<std::pair<int, std::string>, Eigen::Vector3d> points;
  for (const auto& row : readCsv(d / "features.csv"))
    if (row[14] == "1") points[{std::stoi(row[0]), row[2]}] = {std::stod(row[11]), std::stod(row[12]), std::stod(row[13])};
  return points;
}
}  // namespace

TEST(StereoTrack, ARigFileWithOpenCvsLensModelGivesTheSamePointsAsTsais) {
  // The simulated rig's lens is Tsai's q = 1200; described instead by OpenCV's model with the
  // series of q (k1 = −q f², k2 = 3 q² f⁴, k3 = −12 q³ f⁶: within 3e-4 px of Tsai's over the
  // image), the same detections triangulate to the same points within what 3e-4 px moves a point
  // at 1 m (< 1 µm), through geometry.undistort (Newton) and through geometry.undistort_opencv
  // (cv::undistortPoints on the file's coefficients) alike.
  const fs::path d = freshDir("stereo_track_lens");
  const RunResult rec = test::runPipelineFile("sim_view.yaml", {"stages.record.params.directory=" + (d / "rec").string()});
  ASSERT_EQ(rec.status, RunStatus::Completed) << rec.error;
  StereoRig series = DefaultRig::rig();
  for (int i = 0; i < 2; ++i) {
    TsaiIntrinsics k = series.camera[i].intrinsics();
    const double q = k.kappa_per_m2, f2 = k.focal_m * k.focal_m;
    k.lens = LensModel::OpenCv, k.kappa_per_m2 = 0;
    k.opencv = {-q * f2, 3 * q * q * f2 * f2, 0, 0, -12 * q * q * q * f2 * f2 * f2};
    series.camera[i] = CameraModel(k, series.camera[i].pose());
  }
  saveStereoRig(series, (d / "opencv_rig.yaml").string());
  const auto tsai = stereoTrackPoints(d, RHECS_SOURCE_DIR "/pipelines/calibration/default_rig.yaml", "geometry.undistort");
  const auto newton = stereoTrackPoints(d, (d / "opencv_rig.yaml").string(), "geometry.undistort");
  const auto opencv = stereoTrackPoints(d, (d / "opencv_rig.yaml").string(), "geometry.undistort_opencv");
  ASSERT_GE(tsai.size(), 60u);
  ASSERT_EQ(newton.size(), tsai.size());
  ASSERT_EQ(opencv.size(), tsai.size());
  double worst_newton_m = 0, worst_opencv_m = 0;
  for (const auto& [key, p] : tsai) {
    worst_newton_m = std::max(worst_newton_m, (newton.at(key) - p).norm());
    worst_opencv_m = std::max(worst_opencv_m, (opencv.at(key) - p).norm());
  }
  EXPECT_LT(worst_newton_m, 1e-6);
  EXPECT_LT(worst_opencv_m, 1e-6);
  EXPECT_GT(worst_newton_m, 0.0);  // the models do differ: the file's lens was honoured
  fs::remove_all(d);
}

TEST(CameraSourceClock, AFileIsDeliveredAtThePaceOfItsTimeStamps) {
  const fs::path d = freshDir("paced");
  for (int n = 0; n < 20; ++n) cv::imwrite((d / cv::format("%02d.png", n)).string(), cv::Mat(8, 8, CV_8UC1, cv::Scalar(n)));
  const RunResult r = runText("stages:\n  cam: { type: camera.capture, params: { uri: \"" + (d / "%02d.png").string() +
                              "\", sequence_fps: 50 } }\n"
                              "  show: { type: io.preview, in: { image: cam.image }, params: { file: " + (d / "p.png").string() +
                              " } }\nrun: { frames: 0, clock: source }\n");
  ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
  // Frame 19 is due 19/50 s after frame 0: the run cannot be shorter.
  EXPECT_GE(r.stats.wall_s, 19 / 50.0);
  const auto s = test::summaries(r);
  EXPECT_EQ(s.at("cam.frames_delivered") + s.at("cam.frames_skipped"), 20);
  EXPECT_EQ(r.stats.dropped_frames, 0u);
  fs::remove_all(d);
}

TEST(CameraFaults, ACameraThatCannotOpenFailsTheRunAtStartNamingStageDeviceAndReason) {
  const RunResult r = test::runPipelineFile("camera_view.yaml", {"stages.camera.params.uri=/dev/video97"});
  EXPECT_EQ(r.status, RunStatus::Failed);
  EXPECT_NE(r.error.find("stage 'camera' (camera.capture) failed to start: cannot open V4L2 '/dev/video97': No such file or directory"),
            std::string::npos) << r.error;
  EXPECT_EQ(r.stats.frames, 0u);
}

TEST(CameraFaults, ACameraThatStopsDeliveringFailsTheRunWithStageAndFrameAndEveryDeviceIsStopped) {
  test::Probe::get().reset();
  const fs::path d = freshDir("stall");
  // A live pipeline with a frame every 10 s: nothing for longer than the timeout.
  const RunResult r = runText(R"(resources:
  arm: { type: test.device, params: { label: arm } }
stages:
  camera:  { type: camera.capture, params: { uri: "videotestsrc is-live=true ! video/x-raw,framerate=1/10 ! appsink", timeout_s: 0.5 } }
  sink:    { type: io.preview, in: { image: camera.image }, params: { file: )" + (d / "p.png").string() + R"( } }
run: { frames: 0, clock: source }
)");
  EXPECT_EQ(r.status, RunStatus::Failed);
  EXPECT_NE(r.error.find("stage 'camera' (camera.capture) failed on frame 0: GStreamer pipeline"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("no frame for 0.5 s (timeout_s)"), std::string::npos) << r.error;
  const auto events = test::Probe::get().events();
  EXPECT_NE(std::find(events.begin(), events.end(), "safeStop:arm"), events.end());
  fs::remove_all(d);
}
