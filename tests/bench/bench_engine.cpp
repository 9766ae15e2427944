// bench_engine: what the engine costs per hop, and what parallel frames buy.
//
//   build/bin/bench_engine
//
// Chain8Overhead: a source and 8 trivial stages, run by the engine (max_in_flight 1) and as the
// same stage objects called in a plain loop; per_hop_us = (engine - loop) / 8 per frame.
// SpinChainThroughput: 4 stateless stages of 50 us busy work; frames/s at max_in_flight 1 and 4,
// and their ratio (2 cores: the ideal is 2).
// Each benchmark also reports the process's resident memory after it: rss_mb, peak_rss_mb.
#include <benchmark/benchmark.h>

#include <chrono>

#include "rhecs/engine/engine.hpp"
#include "rhecs/engine/memory.hpp"
#include "rhecs/engine/registry.hpp"

namespace {

rhecs::Registry& registry() {
  static rhecs::Registry r;
  static bool loaded = (r.loadPlugins({RHECS_TEST_PLUGIN_DIR}), true);
  (void)loaded;
  return r;
}

rhecs::Pipeline chain(const std::string& stage_type, int n, const std::string& params, int frames, int in_flight) {
  std::string yaml = "stages:\n  s0: { type: test.source }\n";
  for (int i = 1; i <= n; ++i)
    yaml += "  s" + std::to_string(i) + ": { type: " + stage_type + ", in: { in: s" + std::to_string(i - 1) +
            (i == 1 ? ".value" : ".out") + " }" + params + " }\n";
  yaml += "run: { frames: " + std::to_string(frames) + ", max_in_flight: " + std::to_string(in_flight) + " }\n";
  auto l = rhecs::loadPipelineText(yaml, "bench.yaml", registry());
  if (!l.ok()) throw std::runtime_error(l.errors.front().str());
  return *l.pipeline;
}

/// The process's resident memory as counters (MB): now, and its peak so far.
void reportMemory(benchmark::State& state) {
  const rhecs::ResidentMemory m = rhecs::residentMemory();
  state.counters["rss_mb"] = m.now_mb;
  state.counters["peak_rss_mb"] = m.peak_mb;
}

double secondsOf(const std::function<void()>& f) {
  auto t0 = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// The same stages, called directly: the floor the engine is measured against.
double plainLoopSeconds(const rhecs::Pipeline& p, int frames) {
  std::vector<std::unique_ptr<rhecs::Stage>> stages;
  for (auto& s : p.stages) stages.push_back(s.type->create(rhecs::Config(s.name, s.type->contract.type(), s.params, {}, {})));
  const rhecs::Logger quiet;
  return secondsOf([&] {
    for (int f = 0; f < frames; ++f) {
      rhecs::Packet current;
      for (std::size_t i = 0; i < stages.size(); ++i) {
        rhecs::Packet out;
        const rhecs::Packet* in = &current;
        rhecs::Frame frame(p.stages[i].type->contract, static_cast<std::uint64_t>(f), f / 60.0, &in, &out, quiet);
        stages[i]->process(frame);
        current = std::move(out);
      }
      benchmark::DoNotOptimize(current);
    }
  });
}

void Chain8Overhead(benchmark::State& state) {
  const int frames = 5000;
  rhecs::Pipeline p = chain(state.range(0) ? "test.pass_serial" : "test.pass", 8, "", frames, 1);
  double engine_s = 0, loop_s = 0;
  for (auto _ : state) {
    rhecs::Engine engine(p);
    engine_s += secondsOf([&] { engine.run(); });
    loop_s += plainLoopSeconds(p, frames);
  }
  const double n = static_cast<double>(state.iterations()) * frames;
  state.counters["engine_us_per_frame"] = engine_s / n * 1e6;
  state.counters["loop_us_per_frame"] = loop_s / n * 1e6;
  state.counters["per_hop_us"] = (engine_s - loop_s) / n * 1e6 / 8;
  state.counters["ratio"] = engine_s / loop_s;
  state.SetLabel(state.range(0) ? "stateful stages" : "stateless stages");
  reportMemory(state);
}
BENCHMARK(Chain8Overhead)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(5);

void SpinChainThroughput(benchmark::State& state) {
  const int frames = 2000;
  rhecs::Pipeline serial = chain("test.spin", 4, ", params: { spin_us: 50 }", frames, 1);
  rhecs::Pipeline parallel = chain("test.spin", 4, ", params: { spin_us: 50 }", frames, static_cast<int>(state.range(0)));
  double one_s = 0, many_s = 0;
  for (auto _ : state) {
    rhecs::Engine a(serial), b(parallel);
    one_s += secondsOf([&] { a.run(); });
    many_s += secondsOf([&] { b.run(); });
  }
  const double n = static_cast<double>(state.iterations()) * frames;
  state.counters["fps_in_flight_1"] = n / one_s;
  state.counters["fps_in_flight_N"] = n / many_s;
  state.counters["speedup"] = one_s / many_s;
  reportMemory(state);
}
BENCHMARK(SpinChainThroughput)->Arg(4)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace

BENCHMARK_MAIN();
