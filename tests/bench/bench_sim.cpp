// bench_sim: rendering one 640×480 stereo pair, and one step of the simulated joint loop.
// "Views one after the other" renders the two views in turn; each view still spreads the rows of
// its moving parts over the cores (oneTBB), as in sim.stereo_camera.
//
//   build/bin/bench_sim
#include <benchmark/benchmark.h>

#include <oneapi/tbb/parallel_invoke.h>
#include <string>

#include "hand_model.hpp"
#include "rhecs/domain/stereo_rig.hpp"
#include "scene.hpp"

using namespace rhecs;

namespace {

void RenderStereoPair(benchmark::State& state) {
  const StereoRig rig = DefaultRig::rig();
  const FingerKinematics finger;
  sim::SceneState scene;
  scene.joints_rad = {0.1, 0.6, -0.9};
  sim::RenderOptions opt;
  opt.colour = state.range(0) != 0;
  opt.noise_sigma = 2.0;
  opt.antialias = static_cast<int>(state.range(2));
  sim::CameraRenderer r0(sim::SceneLayout{}, 1), r1(sim::SceneLayout{}, 2);
  Image a, b;
  std::uint64_t frame = 0;
  for (auto _ : state) {
    scene.joints_rad[0] = 0.1 + 0.001 * static_cast<double>(frame % 100);  // the finger moves every frame
    if (state.range(1)) {  // as sim.stereo_camera does: the two views on two cores
      tbb::parallel_invoke([&] { r0.render(rig.camera[0], finger, scene, opt, frame, a); },
                           [&] { r1.render(rig.camera[1], finger, scene, opt, frame, b); });
    } else {
      r0.render(rig.camera[0], finger, scene, opt, frame, a);
      r1.render(rig.camera[1], finger, scene, opt, frame, b);
    }
    benchmark::DoNotOptimize(a.pixels.data());
    benchmark::DoNotOptimize(b.pixels.data());
    ++frame;
  }
  state.SetLabel(std::string(opt.colour ? "bgr" : "grey") + ", noise 2, antialias " + std::to_string(opt.antialias) + ", " +
                 (state.range(1) ? "views in parallel" : "views one after the other"));
}
// Antialias 3 (the stage's default) in both formats; 4 (what pipelines/sim_pick_place.yaml uses) in grey.
BENCHMARK(RenderStereoPair)
    ->ArgsProduct({{0, 1}, {0, 1}, {3}})
    ->Args({0, 0, 4})
    ->Args({0, 1, 4})
    ->ArgNames({"bgr", "parallel", "aa"})
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();

void HandStep(benchmark::State& state) {
  sim::HandModelParams p;
  p.backlash_rad.setConstant(0.002);
  sim::HandModel hand(p, {0, 0.6, -0.9});
  JointCommand cmd;
  cmd.mode = JointCommandMode::Velocity;
  cmd.value = {0.5, -0.3, 0.2};
  hand.command(cmd);
  double t = 0;
  for (auto _ : state) {
    t += 1.0 / p.loop_rate_hz;
    hand.advanceTo(t);
    if (hand.steps() % 500 == 0) cmd.value = -cmd.value, hand.command(cmd);
    benchmark::DoNotOptimize(hand.link());
  }
}
BENCHMARK(HandStep);

}  // namespace

BENCHMARK_MAIN();
