#pragma once
// Writing a plugin: include this header, define your stages, and register them:
//
//   RHECS_PLUGIN(my_plugin) {
//     registry.addStage<MyStage>();
//   }
//
// or, in a plugin with a .cpp per stage, put `RHECS_REGISTER_STAGE(MyStage);` in each stage's
// file and an empty `RHECS_PLUGIN(my_plugin) {}` in one of them: a new stage is then one new
// file (and one line in the plugin's CMake SOURCES).
//
// The macro defines the one extern "C" entry point the engine looks for. It carries the ABI
// version the plugin was compiled against; the engine refuses a plugin of another version.
#include <vector>

#include "rhecs/engine/registry.hpp"
#include "rhecs/engine/stage.hpp"

namespace rhecs {

/// Bumped whenever a change to core's headers breaks binary compatibility with plugins.
inline constexpr int kPluginAbiVersion = 4;  // 3: ControlStatus::goal_px; 4: PortSpec::type_param

struct PluginEntry {
  int abi_version;
  const char* name;
  void (*register_types)(Registry& registry);
};

namespace detail {
using TypeAdder = void (*)(Registry&);
/// Types registered by RHECS_REGISTER_* in this shared library. Hidden, so that every plugin
/// has its own list (a default-visibility inline static would be merged across plugins).
__attribute__((visibility("hidden"))) inline std::vector<TypeAdder>& pluginTypeAdders() {
  static std::vector<TypeAdder> adders;
  return adders;
}
struct AutoRegister {
  explicit AutoRegister(TypeAdder add) { pluginTypeAdders().push_back(add); }
};
}  // namespace detail

}  // namespace rhecs

#define RHECS_DETAIL_CONCAT2(a, b) a##b
#define RHECS_DETAIL_CONCAT(a, b) RHECS_DETAIL_CONCAT2(a, b)
#define RHECS_REGISTER_STAGE(Type)                                                      \
  static const ::rhecs::detail::AutoRegister RHECS_DETAIL_CONCAT(rhecs_auto_, __LINE__)( \
      [](::rhecs::Registry& r) { r.addStage<Type>(); })
#define RHECS_REGISTER_RESOURCE(Type)                                                   \
  static const ::rhecs::detail::AutoRegister RHECS_DETAIL_CONCAT(rhecs_auto_, __LINE__)( \
      [](::rhecs::Registry& r) { r.addResource<Type>(); })

#define RHECS_PLUGIN_ENTRY_SYMBOL "rhecs_plugin_entry"

#define RHECS_PLUGIN(plugin_name)                                                              \
  static void rhecs_register_##plugin_name(::rhecs::Registry& registry);                       \
  static void rhecs_register_all_##plugin_name(::rhecs::Registry& registry) {                  \
    for (auto add : ::rhecs::detail::pluginTypeAdders()) add(registry);                        \
    rhecs_register_##plugin_name(registry);                                                    \
  }                                                                                            \
  extern "C" __attribute__((visibility("default"))) const ::rhecs::PluginEntry*                \
  rhecs_plugin_entry() {                                                                       \
    static const ::rhecs::PluginEntry entry{::rhecs::kPluginAbiVersion, #plugin_name,          \
                                            &rhecs_register_all_##plugin_name};                \
    return &entry;                                                                             \
  }                                                                                            \
  static void rhecs_register_##plugin_name([[maybe_unused]] ::rhecs::Registry& registry)
