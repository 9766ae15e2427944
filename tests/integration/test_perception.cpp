// The perception chain on the simulator, against its ground truth.
#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <map>

#include "pipeline_helpers.hpp"

namespace {
std::map<std::string, double> run(const std::string& file, const std::vector<std::string>& overrides) {
  rhecs::RunResult r = rhecs::test::runPipelineFile(file, overrides);
  EXPECT_EQ(r.status, rhecs::RunStatus::Completed) << r.error;
  return rhecs::test::summaries(r);
}
}  // namespace

TEST(Perception, TriangulationFromExactPixelsThroughTheExactRigIsExact) {
  // The oracle detector feeds true pixels; calibration error none: every method recovers the
  // true point to rounding (goal ≤ 1e-9 m), both undistortion models where they are exact.
  for (const char* method : {"geometry.triangulate_midpoint", "geometry.triangulate_optimal", "geometry.triangulate_dlt"}) {
    auto m = run("sim_track.yaml", {"run.frames=40", "stages.features.type=eval.truth_features",
                                    "stages.features.in.truth=cameras.truth", "stages.features.in.in0=", "stages.features.in.in1=",
                                    "stages.triangulate.type=" + std::string(method)});
    for (const char* f : {"fingertip", "object_marker", "object_corner", "pad"}) {
      ASSERT_TRUE(m.count(std::string("errors.") + f + ".max_mm")) << method << " " << f;
      EXPECT_LT(m[std::string("errors.") + f + ".max_mm"], 1e-6) << method << " " << f;  // 1e-6 mm = 1e-9 m
    }
  }
}

TEST(Perception, ThresholdingFindsTheMarkersToSubPixelAccuracy) {
  auto m = run("sim_track.yaml", {"run.frames=240", "stages.cameras.params.noise_sigma=0"});
  // The box marker (a clean disc on a uniform face): bias well under 0.05 px noise-free.
  EXPECT_LT(m["errors.object_marker.cam1.max_px"], 0.05);
  EXPECT_LT(m["errors.object_marker.cam2.max_px"], 0.05);
  EXPECT_LT(m["errors.object_marker.max_mm"], 0.2);
  EXPECT_EQ(m["errors.object_marker.cam1.detected"], 1.0);
  // The fingertip ball, whose rim meets both the table and the dark finger, by its rim fit:
  // 0.013 / 0.015 px RMS measured along the path, 0.042 / 0.065 px at worst, where the finger's
  // links pass right by the ball. (Before the fit preferred the ball's own background, frames
  // with the stalk and link at the rim reached 0.24 px.)
  EXPECT_LT(m["errors.fingertip.cam1.rms_px"], 0.02);
  EXPECT_LT(m["errors.fingertip.cam2.rms_px"], 0.02);
  EXPECT_LT(m["errors.fingertip.cam1.max_px"], 0.08);
  EXPECT_LT(m["errors.fingertip.cam2.max_px"], 0.08);
  EXPECT_EQ(m["errors.fingertip.cam1.detected"], 1.0);
}

TEST(Perception, TsaiAndOpenCvUndistortionAgreeOnTheSeriesEquivalentModel) {
  // With the OpenCV model set to the series expansion of Tsai's q, the two chains give the
  // same 3-D points to well under the detector's own error.
  auto tsai = run("sim_track.yaml", {"run.frames=30", "stages.cameras.params.noise_sigma=0"});
  auto ocv = run("sim_track.yaml", {"run.frames=30", "stages.cameras.params.noise_sigma=0",
                                    "stages.undistort.type=geometry.undistort_opencv"});
  EXPECT_NEAR(tsai["errors.object_marker.rms_mm"], ocv["errors.object_marker.rms_mm"], 0.01);
}

TEST(Perception, ColourSegmentationFindsTheSameMarkers) {
  rhecs::RunResult r = rhecs::test::runPipelineFile("sim_track_colour.yaml", {"run.frames=240", "stages.cameras.params.noise_sigma=0"});
  ASSERT_EQ(r.status, rhecs::RunStatus::Completed) << r.error;
  auto m = rhecs::test::summaries(r);
  EXPECT_LT(m["errors.object_marker.cam1.max_px"], 0.05);
  EXPECT_LT(m["errors.object_marker.cam2.max_px"], 0.05);
  EXPECT_EQ(m["errors.fingertip.cam1.detected"], 1.0);
  EXPECT_EQ(m["errors.fingertip.cam2.detected"], 1.0);
  // The red ball by its rim fit, each pixel required to be a mix of ball and background colour:
  // 0.010 / 0.013 px RMS, 0.046 / 0.049 px max measured noise-free.
  EXPECT_LT(m["errors.fingertip.cam1.rms_px"], 0.02);
  EXPECT_LT(m["errors.fingertip.cam2.rms_px"], 0.02);
  EXPECT_LT(m["errors.fingertip.cam1.max_px"], 0.08);
  EXPECT_LT(m["errors.fingertip.cam2.max_px"], 0.08);
}

TEST(Perception, TheCornerTrackerStartsFromASeedDetection) {
  // start: seed, the seed being the oracle detector's true pixels of the corner (a stand-in for
  // any detector that names the feature): locked from the first frame in both cameras, as
  // accurate as when started from initial_px (0.10 / 0.03 px noise-free).
  std::ifstream in(std::string(RHECS_SOURCE_DIR) + "/pipelines/sim_track_corner.yaml");
  std::string yaml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string oracle = "  oracle:      { type: eval.truth_features, in: { truth: cameras.truth } }\nrun:";
  yaml.replace(yaml.find("run:"), 4, oracle);
  auto l = rhecs::loadPipelineText(yaml, "sim_track_corner (seeded)", rhecs::test::projectPlugins(),
                                   {"run.frames=120", "stages.cameras.params.noise_sigma=0", "stages.marker.params.start=seed",
                                    "stages.marker.params.initial_px=", "stages.marker.in.seed=oracle.features"});
  ASSERT_TRUE(l.ok()) << (l.errors.empty() ? "" : l.errors[0].str());
  rhecs::Engine engine(*l.pipeline);
  const rhecs::RunResult r = engine.run();
  ASSERT_EQ(r.status, rhecs::RunStatus::Completed) << r.error;
  auto m = rhecs::test::summaries(r);
  EXPECT_EQ(m["errors.object_corner.cam1.detected"], 1.0);
  EXPECT_EQ(m["errors.object_corner.cam2.detected"], 1.0);
  EXPECT_LT(m["errors.object_corner.cam1.rms_px"], 0.15);
  EXPECT_LT(m["errors.object_corner.cam2.rms_px"], 0.1);
}

TEST(Perception, ADetectorSearchesOnlyItsRegion) {
  // The finger moves in the middle of both images: a region left of it finds nothing (never a
  // blob elsewhere), one around it finds the ball in every frame.
  auto outside = run("sim_track.yaml", {"run.frames=30", "stages.tip.params.region_px=[0, 0, 200, 480, 0, 0, 200, 480]"});
  EXPECT_EQ(outside["errors.fingertip.cam1.detected"], 0.0);
  EXPECT_EQ(outside["errors.fingertip.cam2.detected"], 0.0);
  auto around = run("sim_track.yaml", {"run.frames=30", "stages.tip.params.region_px=[200, 100, 440, 300, 200, 100, 440, 300]"});
  EXPECT_EQ(around["errors.fingertip.cam1.detected"], 1.0);
  EXPECT_EQ(around["errors.fingertip.cam2.detected"], 1.0);
}

TEST(Perception, AThresholdStageStartsAtItsInitialPxAndFollowsThatBlob) {
  // A window that holds both the ball (250) and the box's marker (230): the stage follows the
  // blob it is started on. At the ball's pixels (read off frame 0: the stage logs where it
  // starts), the fingertip is found in every frame to the usual accuracy against the renderer's
  // truth; at the marker's, the "fingertip" it reports is the marker, tens of pixels from the tip.
  const std::string window = "stages.tip.params.intensity_min=215";
  auto ball = run("sim_track.yaml", {"run.frames=60", window, "stages.tip.params.initial_px=[321, 209, 319, 209]"});
  EXPECT_EQ(ball["errors.fingertip.cam1.detected"], 1.0);
  EXPECT_EQ(ball["errors.fingertip.cam2.detected"], 1.0);
  EXPECT_LT(ball["errors.fingertip.cam1.rms_px"], 0.1);
  EXPECT_LT(ball["errors.fingertip.cam2.rms_px"], 0.1);
  auto marker = run("sim_track.yaml", {"run.frames=60", window, "stages.tip.params.initial_px=[288, 266, 285, 263]"});
  EXPECT_GT(marker["errors.fingertip.cam1.rms_px"], 20.0);
  EXPECT_GT(marker["errors.fingertip.cam2.rms_px"], 20.0);
}
