// Fuzzes --set: the input's lines are overrides ("path=value", value YAML) applied to a fixed,
// valid pipeline (pipelines/sim_pick_place.yaml, which has resources, a feedback edge and a
// repeated input), then validated against the real plugins' contracts.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <exception>
#include <string>
#include <vector>

#include "fuzz_common.hpp"
#include "rhecs/engine/pipeline.hpp"

namespace {

const char* const kPipeline = "pipelines/sim_pick_place.yaml";

const std::string& pipelineText() {
  static const std::string text = rhecs::fuzz::sourceFile(kPipeline);
  return text;
}

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  for (std::size_t at = 0; at < text.size();) {
    const std::size_t nl = text.find('\n', at);
    out.push_back(text.substr(at, nl == std::string::npos ? std::string::npos : nl - at));
    at = nl == std::string::npos ? text.size() : nl + 1;
  }
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  rhecs::fuzz::pluginRegistry();
  // The base pipeline must load as it is: otherwise every input would stop at its errors.
  if (!rhecs::loadPipelineText(pipelineText(), std::string(RHECS_SOURCE_DIR) + "/" + kPipeline, rhecs::fuzz::pluginRegistry()).ok())
    std::abort();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::vector<std::string> overrides = lines(std::string(reinterpret_cast<const char*>(data), size));
  try {
    const rhecs::PipelineLoad l = rhecs::loadPipelineText(pipelineText(), std::string(RHECS_SOURCE_DIR) + "/" + kPipeline,
                                                          rhecs::fuzz::pluginRegistry(), overrides);
    if (l.ok()) (void)rhecs::toDot(*l.pipeline);
    else if (l.errors.empty()) std::abort();  // refused without saying why
    for (const rhecs::Diagnostic& d : l.errors)
      if (d.message.empty() || d.loc.file.empty()) std::abort();
  } catch (const std::exception&) {
    // An exception is an answer (the tool reports it), not a finding.
  }
  return 0;
}
