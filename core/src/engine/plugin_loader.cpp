// Finding and loading plugin shared libraries.
#include <dlfcn.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <set>

#include "rhecs/engine/plugin.hpp"
#include "rhecs/engine/registry.hpp"

namespace fs = std::filesystem;

namespace rhecs {

namespace {
void splitPath(const std::string& list, std::vector<std::string>& out) {
  std::size_t start = 0;
  while (start <= list.size()) {
    std::size_t end = list.find(':', start);
    if (end == std::string::npos) end = list.size();
    if (end > start) out.push_back(list.substr(start, end - start));
    start = end + 1;
  }
}
}  // namespace

std::vector<std::string> environmentPluginDirs() {
  std::vector<std::string> dirs;
  if (const char* env = std::getenv("RHECS_PLUGIN_PATH")) splitPath(env, dirs);
  return dirs;
}

std::vector<std::string> pluginSearchPath(const std::vector<std::string>& explicit_dirs) {
  std::vector<std::string> dirs;
  for (const auto& d : explicit_dirs) splitPath(d, dirs);
  for (auto& d : environmentPluginDirs()) dirs.push_back(std::move(d));
  // Next to this core library: the build tree's plugins for a build, the prefix's for an
  // install, wherever the install was moved to. (The build tree's folder was once searched as
  // well, compiled in: an installed tool then found the build's plugins and warned that its own
  // were shadowed.)
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&pluginSearchPath), &info) && info.dli_fname)
    dirs.push_back((fs::path(info.dli_fname).parent_path() / "rhecs" / "plugins").string());
  else
    dirs.push_back(RHECS_INSTALL_PLUGIN_DIR);  // not found from the library itself: where it was meant to go
  // The same folder named twice is searched once, at its first place.
  std::vector<std::string> unique;
  std::set<std::string> seen;
  for (auto& d : dirs) {
    std::error_code ec;
    fs::path canonical = fs::weakly_canonical(d, ec);
    if (seen.insert(ec ? d : canonical.string()).second) unique.push_back(d);
  }
  return unique;
}

PluginLoadReport Registry::loadPlugins(const std::vector<std::string>& dirs) {
  PluginLoadReport report;
  report.search_dirs = dirs;
  std::set<std::string> loaded_names;  // file names, so a later copy of a plugin is shadowed
  for (const auto& dir : dirs) {
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) {
      report.missing_dirs.push_back(dir);
      continue;
    }
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir, ec))
      if (e.path().extension() == ".so" && (e.is_regular_file() || e.is_symlink())) files.push_back(e.path());
    std::sort(files.begin(), files.end());  // load order must not depend on the file system
    for (const auto& file : files) {
      PluginLoadEntry entry;
      entry.path = file.string();
      if (loaded_names.count(file.filename().string())) {
        entry.problems.push_back("shadowed by a plugin of the same file name earlier on the search path; not loaded");
        report.files.push_back(std::move(entry));
        continue;
      }
      void* handle = dlopen(entry.path.c_str(), RTLD_NOW | RTLD_LOCAL);
      if (!handle) {
        const char* err = dlerror();
        entry.problems.push_back(std::string("dlopen failed: ") + (err ? err : "unknown error"));
        // glibc keeps the message in a per-thread buffer until dlerror() is called again, which
        // frees it; without this LeakSanitizer reported it (24 bytes, _dlerror_run) at times.
        dlerror();
        report.files.push_back(std::move(entry));
        continue;
      }
      using EntryFn = const PluginEntry* (*)();
      auto fn = reinterpret_cast<EntryFn>(dlsym(handle, RHECS_PLUGIN_ENTRY_SYMBOL));
      if (!fn) {
        entry.problems.push_back("not a rhecs plugin: no '" RHECS_PLUGIN_ENTRY_SYMBOL "' entry point (write RHECS_PLUGIN(name) { ... })");
        dlclose(handle);
        report.files.push_back(std::move(entry));
        continue;
      }
      const PluginEntry* info = fn();
      if (!info || info->abi_version != kPluginAbiVersion || !info->register_types) {
        entry.problems.push_back("ABI version mismatch: plugin built for ABI " +
                                 (info ? std::to_string(info->abi_version) : std::string("?")) +
                                 ", this engine is ABI " + std::to_string(kPluginAbiVersion) + "; rebuild the plugin");
        dlclose(handle);
        report.files.push_back(std::move(entry));
        continue;
      }
      entry.plugin_name = info->name ? info->name : "";
      loading_ = &entry;
      try {
        info->register_types(*this);
      } catch (const std::exception& e) {
        entry.problems.push_back(std::string("registration threw: ") + e.what());
      }
      loading_ = nullptr;
      entry.loaded = true;
      handles_.push_back(handle);
      loaded_names.insert(file.filename().string());
      report.files.push_back(std::move(entry));
    }
  }
  return report;
}

}  // namespace rhecs
