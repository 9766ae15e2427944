#pragma once
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "rhecs/engine/pipeline.hpp"
#include "rhecs/engine/registry.hpp"

namespace rhecs::test {

/// A registry with the test plugin and the project's own plugins loaded.
inline Registry& testRegistry() {
  static Registry registry;
  static bool loaded = [] {
    auto report = registry.loadPlugins({RHECS_TEST_PLUGIN_DIR, RHECS_PLUGIN_DIR});
    EXPECT_EQ(report.problemCount(), 0u);
    return true;
  }();
  (void)loaded;
  return registry;
}

inline PipelineLoad loadText(const std::string& yaml, const std::vector<std::string>& overrides = {}) {
  return loadPipelineText(yaml, "t.yaml", testRegistry(), overrides);
}

/// All messages, one per line, for failure output.
inline std::string allErrors(const PipelineLoad& l) {
  std::string out;
  for (auto& d : l.errors) out += d.str() + "\n";
  return out;
}

/// The error at file:line:col whose message contains `fragment`; fails the test if none.
inline ::testing::AssertionResult hasError(const PipelineLoad& l, int line, int col, const std::string& fragment) {
  for (auto& d : l.errors)
    if (d.loc.line == line && d.loc.col == col && d.message.find(fragment) != std::string::npos)
      return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "no error at " << line << ":" << col << " containing '" << fragment
                                       << "'; errors:\n" << allErrors(l);
}

}  // namespace rhecs::test
