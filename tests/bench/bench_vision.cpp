// bench_vision: the perception stages' costs on a rendered 640×480 frame.
//
//   build/bin/bench_vision
//
// With ViSP installed (libvisp-dev; found by find_package(VISP), never required), the same run
// also times vpDot2::track on the same frames.
#include <benchmark/benchmark.h>

#include <opencv2/imgproc.hpp>
#include <vector>

#ifdef RHECS_HAVE_VISP
#include "visp_dot2.hpp"
#endif

#include "blob.hpp"
#include "blob_tracker.hpp"
#include "dlt.hpp"
#include "edge_tracker.hpp"
#include "rim_fit.hpp"
#include "rhecs/domain/stereo_rig.hpp"
#include "rhecs/domain/triangulation.hpp"
#include "scene.hpp"

using namespace rhecs;

namespace {

struct Scene {
  StereoRig rig = DefaultRig::rig();
  FingerKinematics finger;
  sim::SceneState state;
  Image image;
  Scene() {
    state.joints_rad = {0.1, 0.6, -0.9};
    sim::CameraRenderer r(sim::SceneLayout{}, 1);
    r.render(rig.camera[0], finger, state, sim::RenderOptions{}, 0, image);
  }
  Eigen::Vector2d truth(const Eigen::Vector3d& p) const { return *rig.camera[0].projectPoint(p); }
};
const Scene& scene() {
  static Scene s;
  return s;
}

vision::BlobRules tipRules(const benchmark::State& state) {
  vision::BlobRules r;
  r.intensity_min = 241;
  r.component.min_area_px = 20;
  r.component.centre = state.range(0) == 0 ? vision::CentreMethod::Moments : vision::CentreMethod::RimFit;
  return r;
}
const char* centreLabel(const benchmark::State& state) { return state.range(0) == 0 ? "moments" : "rim_fit"; }

void FullFrameDetection(benchmark::State& state) {
  const cv::Mat grey = asMat(scene().image);
  const vision::BlobRules rules = tipRules(state);
  for (auto _ : state) benchmark::DoNotOptimize(vision::findBlob(grey, cv::Rect(0, 0, grey.cols, grey.rows), rules));
  state.SetLabel(centreLabel(state));
}
BENCHMARK(FullFrameDetection)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

void PlainOpenCvThresholdAndMoments(benchmark::State& state) {
  // The peer: cv::threshold + cv::moments on the 0/255 image (binaryImage = false, faster).
  const cv::Mat grey = asMat(scene().image);
  cv::Mat bin;
  for (auto _ : state) {
    cv::threshold(grey, bin, 240, 255, cv::THRESH_BINARY);
    benchmark::DoNotOptimize(cv::moments(bin, false));
  }
}
BENCHMARK(PlainOpenCvThresholdAndMoments)->Unit(benchmark::kMicrosecond);

void TrackingWindowDetection(benchmark::State& state) {
  const cv::Mat grey = asMat(scene().image);
  const Eigen::Vector2d at = scene().truth(scene().finger.forward(scene().state.joints_rad));
  const cv::Rect window(static_cast<int>(at.x()) - 24, static_cast<int>(at.y()) - 24, 49, 49);
  const vision::BlobRules rules = tipRules(state);
  for (auto _ : state) benchmark::DoNotOptimize(vision::findBlob(grey, window, rules, at));
  state.SetLabel(centreLabel(state));
}
BENCHMARK(TrackingWindowDetection)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

/// 32 frames (σ = 2) of the fingertip moving 1–2 px per frame, and its true pixel in each.
struct Sequence {
  std::vector<Image> frames;
  std::vector<Eigen::Vector2d> truth;
  Sequence() {
    const StereoRig rig = DefaultRig::rig();
    const FingerKinematics finger;
    sim::CameraRenderer r(sim::SceneLayout{}, 3);
    for (int f = 0; f < 32; ++f) {
      sim::SceneState s;
      s.joints_rad = {0.1 + 0.004 * f, 0.6, -0.9 + 0.006 * f};
      frames.emplace_back();
      r.render(rig.camera[0], finger, s, sim::RenderOptions{}, static_cast<std::uint64_t>(f), frames.back());
      truth.push_back(*rig.camera[0].projectPoint(finger.forward(s.joints_rad)));
    }
  }
};
const Sequence& sequence() {
  static Sequence s;
  return s;
}

void TrackingAlongASequence(benchmark::State& state) {
  // What vision.threshold does per camera and frame when tracking: the component under the last
  // position, in a 49×49 window around it. Time per frame, and the RMS error against the truth as a counter.
  const Sequence& seq = sequence();
  const vision::BlobRules rules = tipRules(state);
  double sum_sq = 0;
  long n = 0;
  for (auto _ : state) {
    Eigen::Vector2d last = seq.truth[0];
    for (std::size_t f = 0; f < seq.frames.size(); ++f) {
      const auto blob = vision::findBlob(asMat(seq.frames[f]),
                                         cv::Rect(static_cast<int>(last.x()) - 24, static_cast<int>(last.y()) - 24, 49, 49), rules, last);
      if (!blob) state.SkipWithError("lost");
      last = blob->centre_px;
      sum_sq += (last - seq.truth[f]).squaredNorm(), ++n;
    }
  }
  state.SetItemsProcessed(n);
  state.counters["rms_px"] = std::sqrt(sum_sq / static_cast<double>(n));
  state.SetLabel(std::string(centreLabel(state)) + ", 32 frames per iteration");
}
BENCHMARK(TrackingAlongASequence)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

void BlobTrackerAlongASequence(benchmark::State& state) {
  // What vision.threshold's stage does per camera and frame (feature_tracker.hpp): a BlobTracker
  // started on the first frame, then track() on each, with its shape test and learned window.
  const Sequence& seq = sequence();
  vision::BlobTrackerRules rules;
  rules.level = vision::Level::Window;
  rules.intensity_min = 241, rules.intensity_max = 255;
  rules.shape.min_area_px = 20;
  rules.centre = state.range(0) == 0 ? vision::CentreMethod::Moments : vision::CentreMethod::RimFit;
  double sum_sq = 0;
  long n = 0;
  for (auto _ : state) {
    state.PauseTiming();
    vision::BlobTracker tracker(rules);
    if (!tracker.start(asMat(seq.frames[0]), seq.truth[0]).found) state.SkipWithError("not started");
    state.ResumeTiming();
    for (std::size_t f = 1; f < seq.frames.size(); ++f) {
      const vision::TrackResult r = tracker.track(asMat(seq.frames[f]));
      if (!r.found) state.SkipWithError("lost");
      sum_sq += (r.blob.centre_px - seq.truth[f]).squaredNorm(), ++n;
    }
  }
  state.SetItemsProcessed(n);
  state.counters["rms_px"] = std::sqrt(sum_sq / static_cast<double>(n));
  state.SetLabel(std::string(centreLabel(state)) + ", 31 tracked frames per iteration");
}
BENCHMARK(BlobTrackerAlongASequence)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

void PadTrackerAlongASequence(benchmark::State& state) {
  // The place pad as pipelines/sim_pick_place.yaml tracks it (hand-set window 105–135, moments):
  // a large static blob, whose shape test and moments read every pixel of it and its ring.
  const Sequence& seq = sequence();
  const StereoRig rig = DefaultRig::rig();
  const Eigen::Vector2d truth = *rig.camera[0].projectPoint(sim::SceneState{}.pad_centre_m);
  vision::BlobTrackerRules rules;
  rules.level = vision::Level::Window;
  rules.intensity_min = 105, rules.intensity_max = 135, rules.threshold_fraction = 0.7;
  rules.shape.min_area_px = 200, rules.shape.max_area_px = 20000;
  rules.centre = vision::CentreMethod::Moments;
  double sum_sq = 0;
  long n = 0, area = 0;
  for (auto _ : state) {
    state.PauseTiming();
    vision::BlobTracker tracker(rules);
    if (!tracker.start(asMat(seq.frames[0]), truth).found) state.SkipWithError("not started");
    state.ResumeTiming();
    for (std::size_t f = 1; f < seq.frames.size(); ++f) {
      const vision::TrackResult r = tracker.track(asMat(seq.frames[f]));
      if (!r.found) state.SkipWithError("lost");
      sum_sq += (r.blob.centre_px - truth).squaredNorm(), ++n, area = static_cast<long>(r.blob.area_px);
    }
  }
  state.SetItemsProcessed(n);
  state.counters["rms_px"] = std::sqrt(sum_sq / static_cast<double>(n));
  state.counters["area_px"] = static_cast<double>(area);
  state.SetLabel("31 tracked frames per iteration");
}
BENCHMARK(PadTrackerAlongASequence)->Unit(benchmark::kMicrosecond);

#ifdef RHECS_HAVE_VISP
void VispDot2AlongASequence(benchmark::State& state) {
  // The peer: ViSP's vpDot2::track on the same frames, initialised on the true first position.
  const Sequence& seq = sequence();
  std::vector<const std::uint8_t*> frames;
  for (const Image& im : seq.frames) frames.push_back(im.pixels.data());
  const VispDot2Sequence dot(frames, seq.frames[0].width, seq.frames[0].height);
  double sum_sq = 0;
  long n = 0;
  for (auto _ : state) {
    const std::vector<std::array<double, 2>> cogs = dot.track(seq.truth[0].x(), seq.truth[0].y());
    for (std::size_t f = 0; f < cogs.size(); ++f) sum_sq += (Eigen::Vector2d(cogs[f][0], cogs[f][1]) - seq.truth[f]).squaredNorm(), ++n;
  }
  state.SetItemsProcessed(n);
  state.counters["rms_px"] = std::sqrt(sum_sq / static_cast<double>(n));
  state.SetLabel("32 frames per iteration");
}
BENCHMARK(VispDot2AlongASequence)->Unit(benchmark::kMicrosecond);
#endif

void RimFitAlone(benchmark::State& state) {
  // The rim fit's share of the tracking window: from the component's centroid and area.
  const cv::Mat grey = asMat(scene().image);
  const Eigen::Vector2d at = scene().truth(scene().finger.forward(scene().state.joints_rad)) + Eigen::Vector2d(0.3, -0.2);
  for (auto _ : state) benchmark::DoNotOptimize(vision::fitRim(grey, at, 6.5, Eigen::Vector3d(250, 0, 0)));
}
BENCHMARK(RimFitAlone)->Unit(benchmark::kMicrosecond);

void CornerTracking(benchmark::State& state) {
  const cv::Mat grey = asMat(scene().image);
  const sim::FeaturePoints f = sim::featurePoints(scene().finger, scene().state);
  vision::Corner c;
  c.position_px = scene().truth(f.object_corner) + Eigen::Vector2d(0.7, -0.5);
  c.edges[0].direction = {1, 0};
  c.edges[1].direction = {0, 1};
  const vision::EdgeSearch search;
  double contrast;
  for (auto _ : state) benchmark::DoNotOptimize(vision::trackCorner(grey, c, search, &contrast));
}
BENCHMARK(CornerTracking)->Unit(benchmark::kMicrosecond);

void Triangulation(benchmark::State& state) {
  const StereoRig& rig = scene().rig;
  const Eigen::Vector4d g = *rig.observe(DefaultRig::workspaceCentre());
  const Eigen::Vector2d s1 = undistortSensor(rig.camera[0].pixelToSensor(g.head<2>()), rig.camera[0].intrinsics().kappa_per_m2);
  const Eigen::Vector2d s2 = undistortSensor(rig.camera[1].pixelToSensor(g.tail<2>()), rig.camera[1].intrinsics().kappa_per_m2);
  const geometry::DltTriangulation dlt(rig);
  for (auto _ : state) {
    if (state.range(0) == 0)
      benchmark::DoNotOptimize(triangulateMidpoint(rig.camera[0].rayThroughSensor(s1), rig.camera[1].rayThroughSensor(s2)));
    else if (state.range(0) == 1)
      benchmark::DoNotOptimize(triangulateOptimal(rig, s1, s2));
    else
      benchmark::DoNotOptimize(dlt(s1, s2));
  }
  state.SetLabel(state.range(0) == 0 ? "midpoint" : state.range(0) == 1 ? "optimal (Lindstrom niter2)" : "dlt (cv::triangulatePoints)");
}
BENCHMARK(Triangulation)->Arg(0)->Arg(1)->Arg(2);

}  // namespace

BENCHMARK_MAIN();
