// Fuzzes the batch-file loader: the input is a batch file's text; one that loads is expanded
// into its runs. max_runs is small so that expansion stays bounded (a larger batch must be
// refused by the loader, at the axis or repeat that makes it so: that is fuzzed too).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <exception>
#include <string>

#include "batch/batch.hpp"

namespace {
constexpr std::size_t kMaxRuns = 1000;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const rhecs::BatchLoad l = rhecs::loadBatchText(text, RHECS_SOURCE_DIR "/pipelines/batch/fuzz_input.yaml", kMaxRuns);
    if (!l.ok()) {
      if (l.errors.empty()) std::abort();  // refused without saying why
      return 0;
    }
    const std::vector<rhecs::BatchRun> runs = rhecs::expandBatch(*l.spec);
    // The loader counted the runs before expanding: more than it allowed is a bug.
    if (runs.size() > kMaxRuns) std::abort();
    for (const rhecs::BatchRun& r : runs) (void)r.key();
  } catch (const std::exception&) {
    // An exception is an answer (the tool reports it), not a finding.
  }
  return 0;
}
