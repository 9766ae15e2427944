// Fuzzes the pipeline loader and validator: the input is a pipeline file's text, checked
// against the real plugins' contracts. A pipeline that loads is also drawn (toDot), which reads
// every binding and resource reference the validator let through.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <exception>
#include <string>

#include "fuzz_common.hpp"
#include "rhecs/engine/pipeline.hpp"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  rhecs::fuzz::pluginRegistry();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    // Named as a file of pipelines/, so that relative paths in it resolve as they would there.
    const rhecs::PipelineLoad l =
        rhecs::loadPipelineText(text, RHECS_SOURCE_DIR "/pipelines/fuzz_input.yaml", rhecs::fuzz::pluginRegistry());
    if (l.ok()) (void)rhecs::toDot(*l.pipeline);
    // Refused without a word is a bug as much as a crash: the user must be told why.
    else if (l.errors.empty()) std::abort();
    for (const rhecs::Diagnostic& d : l.errors)
      if (d.message.empty() || d.loc.file.empty()) std::abort();
  } catch (const std::exception&) {
    // An exception is an answer (the tool reports it), not a finding.
  }
  return 0;
}
