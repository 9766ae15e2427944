// bench_vision: the perception stages' costs on a rendered 640×480 frame.
//
//   build/bin/bench_vision
#include <benchmark/benchmark.h>

#include <opencv2/imgproc.hpp>

#include "blob.hpp"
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
  const cv::Mat grey = vision::asMat(scene().image);
  const vision::BlobRules rules = tipRules(state);
  for (auto _ : state) benchmark::DoNotOptimize(vision::findBlob(grey, cv::Rect(0, 0, grey.cols, grey.rows), rules));
  state.SetLabel(centreLabel(state));
}
BENCHMARK(FullFrameDetection)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

void PlainOpenCvThresholdAndMoments(benchmark::State& state) {
  // The peer: cv::threshold + cv::moments on the 0/255 image (binaryImage = false, faster).
  const cv::Mat grey = vision::asMat(scene().image);
  cv::Mat bin;
  for (auto _ : state) {
    cv::threshold(grey, bin, 240, 255, cv::THRESH_BINARY);
    benchmark::DoNotOptimize(cv::moments(bin, false));
  }
}
BENCHMARK(PlainOpenCvThresholdAndMoments)->Unit(benchmark::kMicrosecond);

void TrackingWindowDetection(benchmark::State& state) {
  const cv::Mat grey = vision::asMat(scene().image);
  const Eigen::Vector2d at = scene().truth(scene().finger.forward(scene().state.joints_rad));
  const cv::Rect window(static_cast<int>(at.x()) - 24, static_cast<int>(at.y()) - 24, 49, 49);
  const vision::BlobRules rules = tipRules(state);
  for (auto _ : state) benchmark::DoNotOptimize(vision::findBlob(grey, window, rules));
  state.SetLabel(centreLabel(state));
}
BENCHMARK(TrackingWindowDetection)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

void RimFitAlone(benchmark::State& state) {
  // The rim fit's share of the tracking window: from the component's centroid and area.
  const cv::Mat grey = vision::asMat(scene().image);
  const Eigen::Vector2d at = scene().truth(scene().finger.forward(scene().state.joints_rad)) + Eigen::Vector2d(0.3, -0.2);
  for (auto _ : state) benchmark::DoNotOptimize(vision::fitRim(grey, at, 6.5, Eigen::Vector3d(250, 0, 0)));
}
BENCHMARK(RimFitAlone)->Unit(benchmark::kMicrosecond);

void CornerTracking(benchmark::State& state) {
  const cv::Mat grey = vision::asMat(scene().image);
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
  for (auto _ : state) {
    if (state.range(0) == 0)
      benchmark::DoNotOptimize(triangulateMidpoint(rig.camera[0].rayThroughSensor(s1), rig.camera[1].rayThroughSensor(s2)));
    else
      benchmark::DoNotOptimize(triangulateOptimal(rig, s1, s2));
  }
  state.SetLabel(state.range(0) == 0 ? "midpoint" : "optimal (Lindstrom niter2)");
}
BENCHMARK(Triangulation)->Arg(0)->Arg(1);

}  // namespace

BENCHMARK_MAIN();
