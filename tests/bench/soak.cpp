// soak: a realtime pick-and-place loop, run again and again in one process for a given time, to
// show that a rig left running neither grows nor starts to drop frames.
//
//   cmake --build build --target soak && build/bin/soak --minutes 60
//
// Each run is pipelines/sim_pick_place.yaml on the realtime clock (60 Hz) with its own world seed
// (1, 2, ...), in a fresh engine, as `rhecs run` would. After every run it prints the run's frames,
// dropped frames, frame latency and the process's resident memory (VmRSS); at the end, the RSS
// range after the warm-up runs. Exit 0 only when every run completed its task, no frame was
// dropped and the RSS stayed within --rss-band-mb after warm-up; otherwise 1, the reason last.
// Ctrl-C ends it after the run in progress.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "rhecs/engine/engine.hpp"
#include "rhecs/engine/interrupt.hpp"
#include "rhecs/engine/registry.hpp"

namespace {

/// The process's resident set size now, in MB (VmRSS in /proc/self/status).
double residentMb() {
  std::ifstream status("/proc/self/status");
  for (std::string line; std::getline(status, line);)
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;  // the value is in kB
  return 0;
}

struct Totals {
  int runs = 0, failed = 0;
  std::uint64_t frames = 0, dropped = 0;
  double rss_min_mb = 1e300, rss_max_mb = 0;  ///< after the warm-up runs
  std::string first_failure;
};

/// Adds a run to the totals and prints its line.
void record(Totals& t, const rhecs::RunResult& r, int seed, int warmup_runs) {
  const double rss = residentMb();
  ++t.runs, t.frames += r.stats.frames, t.dropped += r.stats.dropped_frames;
  const bool ok = r.status == rhecs::RunStatus::Completed, stopped = r.status == rhecs::RunStatus::Interrupted;
  if (!ok && !stopped && t.first_failure.empty()) t.first_failure = "run " + std::to_string(seed) + ": " + r.error;
  t.failed += !ok && !stopped;
  if (t.runs > warmup_runs) t.rss_min_mb = std::min(t.rss_min_mb, rss), t.rss_max_mb = std::max(t.rss_max_mb, rss);
  std::printf("%d,%d,%s,%llu,%llu,%.0f,%.0f,%.2f\n", t.runs, seed, ok ? "ok" : stopped ? "interrupted" : "failed",
              static_cast<unsigned long long>(r.stats.frames), static_cast<unsigned long long>(r.stats.dropped_frames),
              r.stats.frame_latency_p50_us, r.stats.frame_latency_p99_us, rss);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"soak: realtime pick-and-place runs, again and again, for a given time"};
  double minutes = 60, rss_band_mb = 1;
  int warmup_runs = 3;
  std::string pipeline_file = std::string(RHECS_SOURCE_DIR) + "/pipelines/sim_pick_place.yaml";
  app.add_option("--minutes", minutes, "how long to keep starting runs")->check(CLI::PositiveNumber);
  app.add_option("--pipeline", pipeline_file, "the pipeline to run (realtime clock)")->check(CLI::ExistingFile);
  app.add_option("--warmup-runs", warmup_runs, "runs before the RSS is watched")->check(CLI::NonNegativeNumber);
  app.add_option("--rss-band-mb", rss_band_mb, "how far the RSS may move after warm-up")->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);

  rhecs::InterruptGuard guard;
  rhecs::Registry registry;
  registry.loadPlugins({RHECS_PLUGIN_DIR});
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double, std::ratio<60>>(minutes);
  Totals t;
  std::printf("run,seed,status,frames,dropped,latency_p50_us,latency_p99_us,rss_mb\n");
  for (int seed = 1; std::chrono::steady_clock::now() < end && !guard.interrupted(); ++seed) {
    const rhecs::PipelineLoad load = rhecs::loadPipelineFile(
        pipeline_file, registry, {"run.clock=realtime", "resources.world.params.seed=" + std::to_string(seed)});
    if (!load.ok()) return std::cerr << "soak: " << load.errors.front().str() << "\n", 1;
    rhecs::RunResult r;
    {
      rhecs::Engine engine(*load.pipeline, rhecs::EngineOptions{nullptr, rhecs::LogLevel::Warn});
      r = engine.run(&guard.flag(), &guard.urgentFlag());
    }
    record(t, r, seed, warmup_runs);
  }
  const double band = t.rss_max_mb >= t.rss_min_mb ? t.rss_max_mb - t.rss_min_mb : 0;
  std::fprintf(stderr, "soak: %d runs, %llu frames, %llu dropped, %d failed; RSS after %d warm-up runs %.2f..%.2f MB (band %.2f MB)\n",
               t.runs, static_cast<unsigned long long>(t.frames), static_cast<unsigned long long>(t.dropped), t.failed,
               warmup_runs, t.rss_min_mb > t.rss_max_mb ? 0 : t.rss_min_mb, t.rss_max_mb, band);
  if (t.failed) return std::fprintf(stderr, "soak: failed: %s\n", t.first_failure.c_str()), 1;
  if (t.dropped) return std::fprintf(stderr, "soak: failed: %llu frames dropped\n", static_cast<unsigned long long>(t.dropped)), 1;
  if (band > rss_band_mb) return std::fprintf(stderr, "soak: failed: the RSS moved %.2f MB (> %.2f) after warm-up\n", band, rss_band_mb), 1;
  if (t.runs <= warmup_runs) return std::fprintf(stderr, "soak: failed: too short to judge the RSS (%d runs)\n", t.runs), 1;
  return 0;
}
