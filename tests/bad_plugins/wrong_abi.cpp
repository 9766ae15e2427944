// A plugin built for another ABI version.
#include "rhecs/rhecs.hpp"

static void registerNothing(rhecs::Registry&) {}
extern "C" __attribute__((visibility("default"))) const rhecs::PluginEntry* rhecs_plugin_entry() {
  static const rhecs::PluginEntry entry{rhecs::kPluginAbiVersion + 41, "wrong_abi", &registerNothing};
  return &entry;
}
