// Fuzzes the results.csv reader (`rhecs batch --resume`, `rhecs batch merge`): the input is
// written to a file of a per-process temporary folder, read back as the results.csv of a fixed
// batch (two axes, a repeat, two metrics), and the results read are summarized as the tool
// prints them. readBatchResults throws BatchInputError for what is not a results.csv: an answer.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include "batch/batch.hpp"

namespace {

// Its header: run,controller,calibration,seed,errors.reach_error_mm,reach.frames_to_arrive,status,error,wall_s
const char* const kBatch = R"(base: ../sim_reach.yaml
vary:
  - name: controller
    alternatives:
      visual_servo: { stages.reach.type: control.visual_servo }
      model_based:  { stages.reach.type: control.model_based }
  - name: calibration
    path: resources.world.params.calibration_error
    values: [none, moderate, large]
repeat: { path: resources.world.params.seed, count: 2 }
metrics: [errors.reach_error_mm, reach.frames_to_arrive]
output: fuzz_output
)";

const rhecs::BatchSpec& spec() {
  static const rhecs::BatchSpec s = [] {
    rhecs::BatchLoad l = rhecs::loadBatchText(kBatch, RHECS_SOURCE_DIR "/pipelines/batch/fuzz_results.yaml");
    if (!l.ok()) {
      for (const rhecs::Diagnostic& d : l.errors) std::fprintf(stderr, "fuzz: %s\n", d.str().c_str());
      std::abort();
    }
    return *l.spec;
  }();
  return s;
}

/// results.csv in a folder of this process's own, removed at exit.
const std::string& resultsPath() {
  static const std::string path = [] {
    char dir[] = "/tmp/rhecs-fuzz-results-XXXXXX";
    if (!::mkdtemp(dir)) std::abort();
    static const std::string folder = dir;
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(folder, ec);
    });
    return folder + "/results.csv";
  }();
  return path;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  spec();
  resultsPath();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  {
    std::ofstream out(resultsPath(), std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
    if (!out) std::abort();  // the temporary folder, not the reader
  }
  try {
    const std::vector<rhecs::BatchResult> results = rhecs::readBatchResults(spec(), resultsPath());
    (void)rhecs::batchSummaryTable(spec(), results);
  } catch (const std::exception&) {
    // An exception is an answer (the tool reports it: exit status 2), not a finding.
  }
  return 0;
}
