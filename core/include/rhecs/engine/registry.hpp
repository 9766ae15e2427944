#pragma once
// Registry: every stage and resource type known to this process, with the plugin file each
// came from. Plugins fill it through their entry point (see plugin.hpp).
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "rhecs/engine/config.hpp"
#include "rhecs/engine/contract.hpp"
#include "rhecs/engine/stage.hpp"

namespace rhecs {

struct StageType {
  StageContract contract;
  std::function<std::unique_ptr<Stage>(const Config&)> create;
  std::string origin;  ///< the plugin file, or "(built in)"
};

struct ResourceType {
  ResourceContract contract;
  std::function<std::shared_ptr<Resource>(const Config&)> create;
  std::string origin;
};

/// What happened to one file found on the plugin search path.
struct PluginLoadEntry {
  std::string path;
  bool loaded = false;
  std::string plugin_name;          ///< from the entry point
  std::vector<std::string> types;   ///< stage and resource types it registered
  std::vector<std::string> problems;  ///< why it failed, or what it registered that was refused
};

struct PluginLoadReport {
  std::vector<std::string> search_dirs;        ///< in order, as searched
  std::vector<std::string> missing_dirs;       ///< named but absent
  std::vector<PluginLoadEntry> files;
  std::size_t problemCount() const;
};

class Registry {
 public:
  Registry();
  ~Registry();
  Registry(const Registry&) = delete;
  Registry& operator=(const Registry&) = delete;

  template <class S>
  void addStage() {
    addStage(S::contract(), [](const Config& c) -> std::unique_ptr<Stage> { return std::make_unique<S>(c); });
  }
  template <class R>
  void addResource() {
    addResource(R::contract(), [](const Config& c) -> std::shared_ptr<Resource> { return std::make_shared<R>(c); });
  }
  void addStage(StageContract contract, std::function<std::unique_ptr<Stage>(const Config&)> create);
  void addResource(ResourceContract contract, std::function<std::shared_ptr<Resource>(const Config&)> create);

  const StageType* findStage(std::string_view type) const;
  const ResourceType* findResource(std::string_view type) const;
  std::vector<std::string> stageTypes() const;
  std::vector<std::string> resourceTypes() const;

  /// Load every plugin (*.so) in the directories, in order. A later file with the name of one
  /// already loaded is reported as shadowed, not loaded. Problems never throw: they are in the
  /// report, entry by entry.
  PluginLoadReport loadPlugins(const std::vector<std::string>& dirs);

 private:
  void refuse(std::string message);
  std::map<std::string, StageType, std::less<>> stages_;
  std::map<std::string, ResourceType, std::less<>> resources_;
  std::vector<void*> handles_;  // kept open for the life of the registry (code of its types)
  PluginLoadEntry* loading_ = nullptr;
};

/// The plugin search path, in order: `explicit_dirs` (--plugin-path), RHECS_PLUGIN_PATH
/// (colon-separated), and the plugin folder next to this core library: lib/rhecs/plugins of the
/// build tree for a build, of the prefix for an install (wherever it was moved). An installed
/// tool never looks into the tree it was built in.
std::vector<std::string> pluginSearchPath(const std::vector<std::string>& explicit_dirs);
/// The folders RHECS_PLUGIN_PATH names, in order; none when it is not set.
std::vector<std::string> environmentPluginDirs();

}  // namespace rhecs
