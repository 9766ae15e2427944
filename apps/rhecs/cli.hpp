#pragma once
// What the rhecs commands share: exit codes, help, the logging options, reporting problems and
// loading plugins. The command line is parsed by CLI11.
#include <CLI/CLI.hpp>

#include <map>
#include <string>
#include <vector>

#include "rhecs/engine/log.hpp"
#include "rhecs/engine/pipeline.hpp"
#include "rhecs/engine/registry.hpp"

namespace rhecs::app {

/// Exit status: 0 ok, 1 the run failed, 2 bad usage or an invalid pipeline, 128 + the signal when
/// interrupted (kInterrupted: SIGINT; SIGTERM gives 143, InterruptGuard::exitCode()).
constexpr int kOk = 0, kRunFailed = 1, kBadInput = 2, kInterrupted = 130;

/// Help as this tool shows it: the usage line, the command's text (its footer), then the
/// arguments, options and commands CLI11 lists. A command's description is its line in the list.
class Help : public CLI::Formatter {
 public:
  void usage(const CLI::App* app, std::string line) { usage_[app] = std::move(line); }
  std::string make_help(const CLI::App* app, std::string name, CLI::AppFormatMode mode) const override;
  /// The value's name only ("--jobs N"), not CLI11's type names and markers.
  std::string make_option_opts(const CLI::Option* opt) const override;

 private:
  std::map<const CLI::App*, std::string> usage_;
};

/// A command of parent's: `line_in_list` is its line in the parent's help.
CLI::App* addCommand(CLI::App& parent, const std::string& name, const std::string& line_in_list);

/// --log-level LEVEL and --quiet, for the commands that run pipelines.
struct LogOptions {
  std::string level_name = "info";
  bool quiet = false;
  void addTo(CLI::App* command);
  LogLevel level() const;  ///< --quiet: warn
};

/// Every problem, one per line: file:line:col: error: message.
void printDiagnostics(const std::vector<Diagnostic>& problems);

/// Makes `--plugin-path DIR` an error (exit 2, naming DIR) when DIR is not a folder, for every
/// command: adds the check to app's --plugin-path option, if it has one.
void checkPluginPathFolders(CLI::App& app);

/// Loads the plugins from --plugin-path DIR..., RHECS_PLUGIN_PATH and the default places; a
/// warning line per problem.
void loadPlugins(Registry& registry, const std::vector<std::string>& plugin_dirs);

}  // namespace rhecs::app
