#pragma once
// Run statistics: per stage latency and counts, plus the stages' own summaries.
#include <cstdint>
#include <string>
#include <vector>

#include "rhecs/engine/stage.hpp"

namespace rhecs {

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
  double wall_s = 0;
  double frames_per_s = 0;
  double frame_latency_p50_us = 0, frame_latency_p99_us = 0;  ///< source start to last sink
  std::vector<StageStats> stages;

  std::string table() const;  ///< human-readable, for the end of a run
  std::string json() const;
};

/// Latency samples → summary figures (mean, p50, p99, max), microseconds.
struct LatencySummary {
  double mean = 0, p50 = 0, p99 = 0, max = 0;
};
LatencySummary summarizeLatencies(std::vector<float> samples_us);

}  // namespace rhecs
