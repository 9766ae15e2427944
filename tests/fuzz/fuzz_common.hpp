#pragma once
// What the fuzz targets share: the registry of the real plugins' contracts, loaded once (in
// LLVMFuzzerInitialize, not inside an input, so that its allocations are not counted as an
// input's), and the source tree's files the targets start from.
#include <cstdio>
#include <cstdlib>
#include <string>

#include "rhecs/engine/registry.hpp"
#include "rhecs/text_file.hpp"

namespace rhecs::fuzz {

/// The registry with every plugin of the build tree; aborts (a setup error, not a finding) when
/// a plugin fails to load, since the targets would then fuzz a validator without its types.
inline const Registry& pluginRegistry() {
  static Registry registry;
  static const bool loaded = [] {
    const PluginLoadReport report = registry.loadPlugins({RHECS_PLUGIN_DIR});
    if (report.files.empty() || report.problemCount() != 0) {
      std::fprintf(stderr, "fuzz: the plugins in %s did not all load (%zu files, %zu problems)\n", RHECS_PLUGIN_DIR,
                   report.files.size(), report.problemCount());
      std::abort();
    }
    return true;
  }();
  (void)loaded;
  return registry;
}

/// A file of the source tree (path relative to it), read whole; aborts when it cannot be read.
inline std::string sourceFile(const std::string& relative) {
  const TextFile file = readTextFile(std::string(RHECS_SOURCE_DIR) + "/" + relative);
  if (!file.ok()) {
    std::fprintf(stderr, "fuzz: cannot read %s: %s\n", relative.c_str(), file.error.c_str());
    std::abort();
  }
  return file.text;
}

}  // namespace rhecs::fuzz
