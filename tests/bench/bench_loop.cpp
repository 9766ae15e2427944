// bench_loop: the pick-and-place's perception, task and controller on a recording, run by the
// engine and by a plain loop that calls the same stage objects in the same order, in one run.
//
//   cmake --build build --target bench_loop && build/bin/bench_loop
//
// pipelines/replay_pick_place.yaml on a recording of pipelines/sim_pick_place_record.yaml,
// made first in build/bench_loop/ when it is not there (655 frames, ~180 MB of PNG, ~10 s). The
// views are decoded when the stages are made (io.playback's preload): a frame costs what follows
// the camera only. Counters, per frame: the engine's time (its run_s, the frames' own) and the
// loop's; their ratio; perception per stereo frame (the p50 over the loop's frames of the three
// detectors' time, one after another); the three detectors' p50s in the engine summed (there
// they run at once, each slowed by the others on two cores); the process's peak RSS.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <chrono>
#include <filesystem>
#include <map>

#include "rhecs/engine/engine.hpp"
#include "rhecs/engine/pipeline.hpp"
#include "rhecs/engine/registry.hpp"
#include "rhecs/engine/stats.hpp"

namespace {

namespace fs = std::filesystem;

rhecs::Registry& registry() {
  static rhecs::Registry r;
  static bool loaded = (r.loadPlugins({RHECS_PLUGIN_DIR}), true);
  (void)loaded;
  return r;
}

rhecs::Pipeline load(const std::string& file, const std::vector<std::string>& overrides) {
  auto l = rhecs::loadPipelineFile(std::string(RHECS_SOURCE_DIR) + "/pipelines/" + file, registry(), overrides);
  if (!l.ok()) throw std::runtime_error(l.errors.front().str());
  return *l.pipeline;
}

/// The recording's folder, made by the live pick-and-place if it is not there yet.
std::string recording() {
  const fs::path dir = fs::current_path() / "bench_loop" / "sim_pick_place";
  if (!fs::exists(dir / "frames.csv")) {
    const rhecs::Pipeline p = load("sim_pick_place_record.yaml", {"stages.record.params.directory=" + dir.string(),
                                                                   "stages.log.params.csv=" + (dir / "live.csv").string()});
    rhecs::Engine live(p);  // it keeps a reference to the pipeline
    if (live.run().status != rhecs::RunStatus::Completed) throw std::runtime_error("the recording run failed");
  }
  return dir.string();
}

rhecs::Pipeline replay() {
  const std::string dir = recording();
  return load("replay_pick_place.yaml", {"stages.play.params.directory=" + dir, "stages.log.params.csv=" + dir + "/replay.csv"});
}

/// The pipeline's resources and stages made as the engine makes them, then its frames in a plain
/// loop: each stage in the pipeline's (topological) order, its inputs this frame's outputs (or
/// the last frame's, on a feedback edge), skipped where a required one is absent; until the
/// source ends its stream or a stage ends the run. Returns the loop's seconds and its frames.
/// Why plainLoop cannot run `p` (empty: it can). The loop begins each frame at stage 0 and
/// takes stage 0's end of stream for the source's: so stage 0 must be the source, which the
/// loader's topological order gives today, but the loop should not assume it.
std::string cannotLoop(const rhecs::Pipeline& p) {
  if (p.stages.empty()) return "the pipeline has no stages";
  if (!p.stages.front().contract.isSource())
    return "the plain loop needs the source as stage 0, and stage 0 ('" + p.stages.front().name + "') has inputs";
  return {};
}

struct LoopTimes {
  double s = 0;
  std::uint64_t frames = 0;
  /// Per frame, the three detectors' time in all (each one's two views on two cores, one
  /// detector after another): perception per stereo frame, without the engine's overlap of them.
  rhecs::LatencyHistogram perception_us;
};

LoopTimes plainLoop(const rhecs::Pipeline& p) {
  if (const std::string why = cannotLoop(p); !why.empty()) throw std::runtime_error(why);
  const rhecs::RunInfo info{p.run.rate_hz, false, false};
  std::map<std::string, std::shared_ptr<rhecs::Resource>, std::less<>> by_name;
  auto resourcesOf = [&](const auto& c, const auto& params) {
    std::map<std::string, std::shared_ptr<rhecs::Resource>, std::less<>> out;
    for (const rhecs::ParamSpec& s : c.params())
      if (s.type == rhecs::ParamType::Resource) out[s.name] = by_name.at(std::get<std::string>(params.at(s.name)));
    return out;
  };
  for (const rhecs::PipelineResource& r : p.resources)
    by_name[r.name] = r.type->create(rhecs::Config(r.name, r.type->contract.type(), r.params, resourcesOf(r.type->contract, r.params), info));
  std::vector<std::unique_ptr<rhecs::Stage>> stages;
  for (const rhecs::PipelineStage& s : p.stages)
    stages.push_back(s.type->create(rhecs::Config(s.name, s.contract.type(), s.params, resourcesOf(s.contract, s.params), info)));
  // Per stage: its input pointers (into `out` or `last`), fixed for the run.
  std::vector<std::vector<rhecs::Packet>> out(p.stages.size()), last(p.stages.size());
  std::vector<std::vector<const rhecs::Packet*>> in(p.stages.size());
  for (std::size_t i = 0; i < p.stages.size(); ++i) {
    const auto& ports = p.stages[i].contract.inputs();
    out[i].resize(p.stages[i].contract.outputs().size()), last[i].resize(out[i].size());
    in[i].assign(ports.size(), nullptr);
  }
  for (std::size_t i = 0; i < p.stages.size(); ++i)
    for (const rhecs::InputBinding& b : p.stages[i].inputs) {
      const auto& ports = p.stages[i].contract.inputs();
      const auto k = static_cast<std::size_t>(std::find_if(ports.begin(), ports.end(), [&](auto& q) { return q.name == b.port; }) - ports.begin());
      in[i][k] = &(b.previous_frame ? last : out)[b.from_stage][b.from_output];
    }
  const rhecs::Logger quiet;
  LoopTimes times;
  std::uint64_t& frames = times.frames;
  const auto t0 = std::chrono::steady_clock::now();
  for (bool ended = false, source_ended = false; !ended; ++frames) {
    double perception_us = 0;
    for (std::size_t i = 0; i < stages.size(); ++i)  // copied, not swapped: the pointers in `in` stay put
      std::copy(out[i].begin(), out[i].end(), last[i].begin()), std::fill(out[i].begin(), out[i].end(), rhecs::Packet{});
    for (std::size_t i = 0; i < stages.size() && !source_ended; ++i) {
      const auto& ports = p.stages[i].contract.inputs();
      bool absent = false;
      for (std::size_t k = 0; k < ports.size(); ++k) absent |= !ports[k].optional && (!in[i][k] || in[i][k]->empty());
      if (absent) continue;
      rhecs::Frame f(p.stages[i].contract, frames, static_cast<double>(frames) / p.run.rate_hz, in[i].data(), out[i].data(), quiet);
      const bool detector = p.stages[i].contract.type() == "vision.threshold";
      const auto start = std::chrono::steady_clock::now();
      stages[i]->process(f);
      if (detector) perception_us += std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count();
      // The source's end: no frame. Another stage's (a task done): this frame goes on downstream.
      if (f.isEndOfStream()) ended = true, source_ended = i == 0;
    }
    if (source_ended) --frames;
    else times.perception_us.add(perception_us);
  }
  times.s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (auto& st : stages) st->close();
  return times;
}

double peakRssMb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;  // kB on Linux
}

void ReplayPickPlace(benchmark::State& state) {
  const rhecs::Pipeline p = replay();
  if (const std::string why = cannotLoop(p); !why.empty()) return state.SkipWithError(why.c_str());
  double engine_s = 0, loop_s = 0, perception_us = 0, loop_perception_us = 0;
  std::uint64_t engine_frames = 0, loop_frames = 0;
  for (auto _ : state) {
    {  // The engine's stages (io.playback's preloaded views among them) gone before the loop makes
       // its own: with both alive at once the peak RSS counted the views twice.
      rhecs::Engine engine(p);
      const rhecs::RunResult r = engine.run();
      if (r.status != rhecs::RunStatus::Completed) state.SkipWithError(("engine run: " + r.error).c_str());
      engine_s += r.stats.run_s, engine_frames += r.stats.frames;
      for (const rhecs::StageStats& s : r.stats.stages)
        if (s.type == "vision.threshold") perception_us += s.p50_us;
    }
    const LoopTimes t = plainLoop(p);
    loop_s += t.s, loop_frames += t.frames, loop_perception_us += t.perception_us.quantile(0.5);
  }
  const double runs = static_cast<double>(state.iterations());
  state.counters["engine_us_per_frame"] = engine_s / static_cast<double>(engine_frames) * 1e6;
  state.counters["loop_us_per_frame"] = loop_s / static_cast<double>(loop_frames) * 1e6;
  state.counters["ratio"] = (engine_s / static_cast<double>(engine_frames)) / (loop_s / static_cast<double>(loop_frames));
  state.counters["perception_us_per_stereo_frame"] = loop_perception_us / runs;
  state.counters["detectors_p50s_summed_us"] = perception_us / runs;
  state.counters["frames"] = static_cast<double>(engine_frames) / runs;
  state.counters["peak_rss_mb"] = peakRssMb();
  state.SetLabel("tip + object + pad detectors, pick_place, visual_servo, recorder");
}
BENCHMARK(ReplayPickPlace)->Unit(benchmark::kMillisecond)->Iterations(2)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
