#include "cli.hpp"

#include <algorithm>
#include <filesystem>
#include <iostream>

#include "describe.hpp"

namespace rhecs::app {

std::string Help::make_help(const CLI::App* app, std::string, CLI::AppFormatMode mode) const {
  if (mode == CLI::AppFormatMode::Sub) return make_expanded(app);
  const auto u = usage_.find(app);
  return "usage: " + (u == usage_.end() ? app->get_name() : u->second) + "\n\n" + app->get_footer() + make_positionals(app) +
         make_groups(app, mode) + make_subcommands(app, mode);
}

std::string Help::make_option_opts(const CLI::Option* opt) const {
  return opt->get_positional() || opt->get_option_text().empty() ? "" : " " + opt->get_option_text();
}

CLI::App* addCommand(CLI::App& parent, const std::string& name, const std::string& line_in_list) {
  CLI::App* command = parent.add_subcommand(name, line_in_list)->group("Commands");
  command->set_help_flag("-h,--help", "this help");
  return command;
}

void LogOptions::addTo(CLI::App* command) {
  const CLI::Validator known(
      [](std::string& name) {
        return parseLogLevel(name) ? std::string() : "'" + name + "' is not a log level (valid: debug, info, warn, error, off)";
      },
      "LEVEL");
  CLI::Option* level = command->add_option("--log-level", level_name,
                                           "the least a stage's line must be to be shown:\n"
                                           "debug, info (the default), warn, error or off");
  level->option_text("LEVEL")->check(known);
  command->add_flag("--quiet", quiet, "only warnings and errors: --log-level warn")->excludes(level);
}

LogLevel LogOptions::level() const { return quiet ? LogLevel::Warn : parseLogLevel(level_name).value_or(LogLevel::Info); }

void printDiagnostics(const std::vector<Diagnostic>& problems) {
  for (const Diagnostic& d : problems) std::cerr << d.loc.str() << ": error: " << d.message << "\n";
}

void checkPluginPathFolders(CLI::App& app) {
  CLI::Option* option = app.get_option_no_throw("--plugin-path");
  if (!option) return;
  option->check(CLI::Validator(
      [](std::string& dir) {
        std::error_code ec;
        return std::filesystem::is_directory(dir, ec) ? std::string()
                                                      : "no such folder '" + dir + "' (--plugin-path takes a folder holding plugins)";
      },
      ""));
}

void loadPlugins(Registry& registry, const std::vector<std::string>& plugin_dirs) {
  const auto report = registry.loadPlugins(pluginSearchPath(plugin_dirs));
  if (report.problemCount()) std::cerr << describeLoadReport(report, false) << "(details: rhecs stages -v)\n";
  // Not an error (the variable may be set for every shell), but never silent.
  for (const std::string& dir : environmentPluginDirs())
    if (std::find(report.missing_dirs.begin(), report.missing_dirs.end(), dir) != report.missing_dirs.end())
      std::cerr << "rhecs: warning: RHECS_PLUGIN_PATH names '" << dir << "', which is not a folder; ignored\n";
}

}  // namespace rhecs::app
