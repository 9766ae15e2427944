#pragma once
// The process's resident memory: what a run's statistics, the benchmarks and a batch report.
#include <cstdint>

namespace rhecs {

struct ResidentMemory {
  double peak_mb = 0;  ///< the most the process has held resident since it started (getrusage ru_maxrss)
  double now_mb = 0;   ///< resident now (/proc/self/statm); 0 where it cannot be read
};

/// This process's peak and current resident set size, in MB (2^20 bytes).
ResidentMemory residentMemory();

}  // namespace rhecs
