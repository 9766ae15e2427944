#include "rhecs/engine/memory.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace rhecs {

ResidentMemory residentMemory() {
  ResidentMemory m;
  // statm's second field: resident pages. Read with stdio: one line, no allocation to speak of.
  if (std::FILE* f = std::fopen("/proc/self/statm", "r")) {
    unsigned long long size = 0, resident = 0;
    if (std::fscanf(f, "%llu %llu", &size, &resident) == 2)
      m.now_mb = static_cast<double>(resident) * static_cast<double>(sysconf(_SC_PAGESIZE)) / (1024.0 * 1024.0);
    std::fclose(f);
  }
  rusage usage{};
  if (getrusage(RUSAGE_SELF, &usage) == 0) m.peak_mb = static_cast<double>(usage.ru_maxrss) / 1024.0;  // Linux: kB
  // The kernel's high-water mark is updated lazily (and statm counts a few pages it does not):
  // a peak below the current figure would read as nonsense.
  m.peak_mb = std::max(m.peak_mb, m.now_mb);
  return m;
}

}  // namespace rhecs
