#pragma once
// Running the repository's pipeline files in-process, with the project's plugins.
#include <gtest/gtest.h>

#include <map>
#include <string>
#include <vector>

#include "rhecs/engine/engine.hpp"
#include "rhecs/engine/registry.hpp"

namespace rhecs::test {

inline Registry& projectPlugins() {
  static Registry r;
  static bool loaded = [] {
    EXPECT_EQ(r.loadPlugins({RHECS_PLUGIN_DIR}).problemCount(), 0u);
    return true;
  }();
  (void)loaded;
  return r;
}

/// Runs pipelines/`file` with overrides; fails the test if it does not load.
inline RunResult runPipelineFile(const std::string& file, const std::vector<std::string>& overrides) {
  auto l = loadPipelineFile(std::string(RHECS_SOURCE_DIR) + "/pipelines/" + file, projectPlugins(), overrides);
  EXPECT_TRUE(l.ok()) << (l.errors.empty() ? "" : l.errors[0].str());
  if (!l.ok()) return {};
  Engine engine(*l.pipeline, EngineOptions{nullptr, LogLevel::Warn});  // the stages' info lines would drown the test's
  return engine.run();
}

/// Every stage's summary, as "stage.key" → value.
inline std::map<std::string, double> summaries(const RunResult& r) {
  std::map<std::string, double> m;
  for (auto& s : r.stats.stages)
    for (auto& [k, v] : s.summary) m[s.name + "." + k] = v;
  return m;
}

}  // namespace rhecs::test
