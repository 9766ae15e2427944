#pragma once
// Run statistics: per stage latency and counts, plus the stages' own summaries.
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "rhecs/engine/stage.hpp"

namespace rhecs {

/// Latency summary figures, microseconds.
struct LatencySummary {
  double mean = 0, p50 = 0, p99 = 0, max = 0;
};

/// A histogram bin: `count` latencies in [lo_us, hi_us).
struct LatencyBin {
  double lo_us = 0, hi_us = 0;
  std::uint64_t count = 0;
};

/// Latencies in fixed memory however long the run (a rig runs for days): counts in log-spaced
/// buckets 1 % wide from 0.01 µs to 10⁸ µs (100 s), outside that in the first or last; the
/// mean, minimum and maximum exact. A quantile is percentile()'s definition over the order
/// statistics, each taken as its bucket's geometric centre (within 0.5 %, inside [min, max]).
class LatencyHistogram {
 public:
  LatencyHistogram();
  void add(double us);
  std::uint64_t count() const { return n_; }
  double quantile(double q) const;
  LatencySummary summary() const;
  /// Coarser log-spaced bins, `per_decade` to a decade (edges 10^(k / per_decade) µs), only
  /// those with counts, in order; each 1 % bucket counted whole in the bin holding its centre
  /// (a sample within 1 % of an edge may be counted in the bin next to it).
  std::vector<LatencyBin> bins(int per_decade) const;

 private:
  double orderStatistic(std::uint64_t k) const;  // the k-th smallest sample (0-based), as its bucket's centre
  std::vector<std::uint64_t> counts_;
  std::uint64_t n_ = 0;
  double sum_ = 0, min_ = 0, max_ = 0;
};

/// A latency's distribution as the statistics report it: count, p50, p99, max and bins.
struct LatencyDistribution {
  std::uint64_t count = 0;
  double p50_us = NAN, p99_us = NAN, max_us = NAN;  ///< NaN with no samples
  std::vector<LatencyBin> bins;               ///< 10 a decade (LatencyHistogram::bins)
  static LatencyDistribution of(const LatencyHistogram& h);
};

struct StageStats {
  std::string name, type;
  std::uint64_t frames = 0;   ///< frames processed
  std::uint64_t skipped = 0;  ///< frames not processed: a required input was absent
  double mean_us = 0, p50_us = 0, p99_us = 0, max_us = 0;  ///< process() latency
  double busy_s = 0;          ///< total time inside process()
  Metrics summary;
};

struct RunStats {
  std::string pipeline;
  std::uint64_t frames = 0;          ///< frames that entered the graph
  std::uint64_t dropped_frames = 0;  ///< frames the realtime clock dropped at the source
  double wall_s = 0;      ///< the whole run: start-up (stages constructed, plugins' set-up), frames, shutdown
  double run_s = 0;       ///< from the first frame's start to the last frame's end
  double frames_per_s = 0;  ///< frames / run_s: the frames' own pace, start-up and shutdown left out
  double frame_latency_p50_us = 0, frame_latency_p99_us = 0;  ///< source start to last sink
  /// Per frame, from the source stage's end (source out: the grab) to the end of the last stage
  /// after it that is not a sink (command out: a sink's outputs feed no stage, so the last stage
  /// feeding one, e.g. the controller feeding the hand, produced what the actuators get). Frames
  /// where the source gave nothing or no such stage ran are not counted.
  LatencyDistribution command_latency;
  double peak_rss_mb = 0;  ///< the process's peak resident memory at the end of the run (ru_maxrss)
  double rss_mb = 0;       ///< the process's resident memory at the end of the run
  std::vector<StageStats> stages;

  std::string table() const;  ///< human-readable, for the end of a run
  /// {pipeline, frames, dropped_frames, wall_s, run_s, frames_per_s, frame_latency_p50_us,
  /// frame_latency_p99_us, command_latency: {frames, p50_us, p99_us, max_us, bins: [{lo_us,
  /// hi_us, count}]}, peak_rss_mb, rss_mb, stages: [{name, type, frames, skipped, mean_us,
  /// p50_us, p99_us, max_us, busy_s, summary: {KEY: value}}]}; a figure that is not finite is null.
  std::string json() const;
};

struct RunResult;
/// RunStats::json() of the run, with its "status" after "pipeline" ("completed", "task failed",
/// "failed", "interrupted") and, when there is one, its "error" (what `rhecs run --stats` writes).
std::string json(const RunResult& result);

/// The q-quantile (0 ≤ q ≤ 1, clamped) of values by linear interpolation between order
/// statistics: sorted x[0..n-1], h = q (n - 1), x[⌊h⌋] + (h - ⌊h⌋)(x[⌊h⌋+1] - x[⌊h⌋]) (the
/// definition of R's type 7 and NumPy's default). NaN for no values. The one percentile of the
/// project: run statistics, batch summaries and plots all use it.
double percentile(std::vector<double> values, double q);

}  // namespace rhecs
