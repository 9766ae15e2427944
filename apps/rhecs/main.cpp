// rhecs: run, check, inspect and draw pipelines; run batches of them.
#include <csignal>
#include <fstream>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "batch_command.hpp"
#include "keys_command.hpp"
#include "calibrate_command.hpp"
#include "cli.hpp"
#include "describe.hpp"
#include "view_command.hpp"
#include "rhecs/engine/engine.hpp"
#include "rhecs/engine/interrupt.hpp"
#include "rhecs/engine/pipeline.hpp"
#include "rhecs/engine/plugin.hpp"
#include "rhecs/engine/registry.hpp"

using namespace rhecs::app;

namespace {

struct PipelineOptions {
  std::string file, stats_file, frames;
  std::optional<std::string> view;  ///< --view [ADDR:PORT]: "" the default address
  std::vector<std::string> overrides;
  /// --set in order, then --frames (it is the same as --set run.frames=N, and wins)
  std::vector<std::string> all() const {
    std::vector<std::string> o = overrides;
    if (!frames.empty()) o.push_back("run.frames=" + frames);
    return o;
  }
};

/// The plugins into registry, then the pipeline, checked; nullopt (its problems printed) when invalid.
std::optional<rhecs::Pipeline> load(const std::vector<std::string>& plugin_dirs, const PipelineOptions& p, rhecs::Registry& registry) {
  loadPlugins(registry, plugin_dirs);
  rhecs::PipelineLoad loaded = rhecs::loadPipelineFile(p.file, registry, p.all());
  if (loaded.ok()) return std::move(loaded.pipeline);
  printDiagnostics(loaded.errors);
  std::cerr << loaded.errors.size() << (loaded.errors.size() == 1 ? " error" : " errors") << " in " << p.file << "\n";
  return std::nullopt;
}

int writeStatsFile(const std::string& path, const rhecs::RunResult& result) {
  if (path.empty()) return kOk;
  std::ofstream out(path);
  out << rhecs::json(result);
  if (out) return kOk;
  std::cerr << "rhecs: cannot write statistics to '" << path << "'\n";
  return kRunFailed;
}

/// The live view when --view was given; an error message (exit 2) when it cannot be served.
std::unique_ptr<ViewSession> startView(const PipelineOptions& p, const rhecs::Pipeline& pipeline, std::string& error) {
  if (!p.view) return nullptr;
  try {
    return std::make_unique<ViewSession>(*p.view, pipeline);
  } catch (const std::exception& e) {
    error = e.what();
  }
  return nullptr;
}

int cmdRun(const std::vector<std::string>& plugin_dirs, const PipelineOptions& p, const LogOptions& log) {
  // From here on Ctrl-C and SIGTERM stop cleanly, even while plugins load: the run then ends at once.
  rhecs::InterruptGuard guard;
  rhecs::Registry registry;
  auto pipeline = load(plugin_dirs, p, registry);
  if (!pipeline) return kBadInput;
  std::string view_error;
  const std::unique_ptr<ViewSession> view = startView(p, *pipeline, view_error);
  if (!view_error.empty()) return std::cerr << "rhecs: " << view_error << "\n", kBadInput;
  std::cerr << "rhecs: running " << pipeline->name << " (" << p.file << "); Ctrl-C stops cleanly, a second Ctrl-C at once"
            << std::endl;
  // The engine, its stages and their loggers are gone before the outcome is printed: nothing they
  // say can come after it.
  const rhecs::RunResult result = [&] {
    rhecs::EngineOptions options{nullptr, log.level()};  // its lines: stderr
    if (view) view->attach(options);
    rhecs::Engine engine(*pipeline, options);
    return engine.run(&guard.flag(), &guard.urgentFlag());
  }();
  if (view) view->close();
  std::cout << result.stats.table() << std::flush;
  const int stats_written = writeStatsFile(p.stats_file, result);
  // The outcome is the last line on stderr: what a person or a script reads first.
  switch (result.status) {
    case rhecs::RunStatus::Completed: return stats_written;
    case rhecs::RunStatus::Interrupted:
      if (view && view->stopped() && guard.signal() == SIGINT)
        return std::cerr << "rhecs: stopped from the live view after " << result.stats.frames
                         << " frames; devices stopped safely\n", guard.exitCode();
      std::cerr << "rhecs: interrupted by " << rhecs::InterruptGuard::signalName(guard.signal()) << " after "
                << result.stats.frames << " frames" << (guard.urgentFlag() ? " (a second signal: the frames in flight cut short)" : "")
                << "; devices stopped safely\n";
      return guard.signal() ? guard.exitCode() : kInterrupted;
    case rhecs::RunStatus::TaskFailed:
      std::cerr << "rhecs: the task failed: " << result.error << "\n";
      return kRunFailed;
    case rhecs::RunStatus::Failed:
      std::cerr << "rhecs: " << result.error << "\n";
      return kRunFailed;
  }
  return kRunFailed;
}

int cmdValidate(const std::vector<std::string>& plugin_dirs, const PipelineOptions& p) {
  rhecs::Registry registry;
  auto pipeline = load(plugin_dirs, p, registry);
  if (!pipeline) return kBadInput;
  std::cout << p.file << ": ok (" << pipeline->stages.size() << " stages, " << pipeline->resources.size() << " resources)\n";
  return kOk;
}

int cmdGraph(const std::vector<std::string>& plugin_dirs, const PipelineOptions& p) {
  rhecs::Registry registry;
  auto pipeline = load(plugin_dirs, p, registry);
  if (!pipeline) return kBadInput;
  std::cout << rhecs::toDot(*pipeline);
  return kOk;
}

void listTypes(const char* title, const std::vector<std::string>& names, auto find) {
  std::cout << title << ":\n";
  for (auto& name : names)
    std::cout << "  " << name << std::string(name.size() < 30 ? 30 - name.size() : 1, ' ') << find(name)->contract.doc() << "\n";
}

int cmdStages(const std::vector<std::string>& plugin_dirs, bool verbose) {
  rhecs::Registry registry;
  if (verbose) std::cout << describeLoadReport(registry.loadPlugins(rhecs::pluginSearchPath(plugin_dirs)), true) << "\n";
  else loadPlugins(registry, plugin_dirs);
  listTypes("Stage types", registry.stageTypes(), [&](const std::string& n) { return registry.findStage(n); });
  listTypes("Resource types", registry.resourceTypes(), [&](const std::string& n) { return registry.findResource(n); });
  return kOk;
}

int cmdDescribe(const std::vector<std::string>& plugin_dirs, const std::string& name) {
  rhecs::Registry registry;
  loadPlugins(registry, plugin_dirs);
  if (auto* s = registry.findStage(name)) return std::cout << describeStage(*s), kOk;
  if (auto* r = registry.findResource(name)) return std::cout << describeResource(*r), kOk;
  std::vector<std::string> all = registry.stageTypes();
  for (auto& r : registry.resourceTypes()) all.push_back(r);
  std::cerr << "rhecs: no stage or resource type '" << name << "'";
  std::vector<std::string> close;
  for (auto& c : all)  // a cheap "did you mean": shared prefix or substring
    if (c.find(name) != std::string::npos || name.find(c) != std::string::npos) close.push_back(c);
  if (!close.empty()) {
    std::cerr << "; did you mean:";
    for (auto& c : close) std::cerr << " " << c;
  }
  std::cerr << " ('rhecs stages' lists them all)\n";
  return kBadInput;
}

/// FILE and --set, for the commands that take a pipeline.
void addPipelineOptions(CLI::App* cmd, PipelineOptions& p) {
  cmd->add_option("FILE", p.file, "the pipeline file")->option_text("FILE");
  cmd->add_option("--set", p.overrides,
                  "override anything in the file before it is checked, e.g.\n"
                  "--set stages.noisy.params.sigma=0.5   --set run.clock=realtime\n"
                  "paths: name, run.KEY, stages.NAME.type, stages.NAME.params.KEY,\n"
                  "stages.NAME.in.PORT, resources.NAME.type, resources.NAME.params.KEY;\n"
                  "an empty value removes: stages.x.in.b= disconnects, params.k= restores the default")
      ->option_text("path=value")
      ->allow_extra_args(false);
}

struct Commands {
  std::vector<std::string> plugin_dirs;
  PipelineOptions pipeline;
  LogOptions log;
  BatchArgs batch;
  CalibrateArgs calibrate;
  KeysCommand keys;
  bool verbose = false;
  std::string type;
};

void addRun(CLI::App& app, Help& help, Commands& c) {
  CLI::App* run = addCommand(app, "run", "run a pipeline");
  help.usage(run, "rhecs run FILE [--set path=value]... [--frames N] [--stats FILE] [--view [ADDR:PORT]] [--log-level LEVEL] [--quiet]");
  run->footer(R"(Runs the pipeline FILE to its end (run.frames, the source's end, or Ctrl-C), then prints a
table of per-stage statistics and the stages' summaries. The stages' messages go to stderr, a
line each with its level, stage and frame; the run's outcome is the last line there.

--view serves a live web page of the run: the camera views with every feature, the goal and
the truth drawn on them, the task's phase, the errors over time, each stage's times; pause,
step and stop (the same safe stop as Ctrl-C, exit 130). Its address is printed at the start.
On 127.0.0.1 (the default, a free port) it is this machine's; on any other address, e.g.
--view 0.0.0.0:8080, every request needs the token printed with the address.
)");
  addPipelineOptions(run, c.pipeline);
  run->add_option("--frames", c.pipeline.frames, "same as --set run.frames=N")->option_text("N");
  run->add_option("--stats", c.pipeline.stats_file, "also write the statistics and the outcome as JSON to FILE")
      ->option_text("FILE");
  run->add_option("--view", c.pipeline.view, "serve a live view of the run at ADDR:PORT, :PORT or PORT\n(default 127.0.0.1 and a free port)")
      ->option_text("[ADDR:PORT]")
      ->expected(0, 1);
  c.log.addTo(run);
}

void addValidate(CLI::App& app, Help& help, Commands& c) {
  CLI::App* validate = addCommand(app, "validate", "check a pipeline, report every problem");
  help.usage(validate, "rhecs validate FILE [--set path=value]...");
  validate->footer(R"(Checks FILE against the installed stage contracts without running it, and prints every
problem as file:line:col: message. Exit status 0 if valid, 2 if not.
)");
  addPipelineOptions(validate, c.pipeline);
}

void addGraph(CLI::App& app, Help& help, Commands& c) {
  CLI::App* graph = addCommand(app, "graph", "Graphviz dot of a pipeline (rhecs graph f.yaml | dot -Tpng)");
  help.usage(graph, "rhecs graph FILE [--set path=value]...");
  graph->footer(R"(Prints the pipeline as a Graphviz dot graph; edges carry the port names and packet types.
  rhecs graph pipelines/x.yaml | dot -Tpng -o x.png
)");
  addPipelineOptions(graph, c.pipeline);
}

void addStages(CLI::App& app, Help& help, Commands& c) {
  CLI::App* stages = addCommand(app, "stages", "list stage and resource types (-v: plugin load report)");
  help.usage(stages, "rhecs stages [-v]");
  stages->footer(R"(Lists every stage and resource type the plugins provide. -v also shows the plugin search
path and, for each file found, whether it loaded and why not.
)");
  stages->add_flag("-v,--verbose", c.verbose, "the plugin search path and load report");
}

void addDescribe(CLI::App& app, Help& help, Commands& c) {
  CLI::App* describe = addCommand(app, "describe", "ports, parameters, defaults, ranges, docs of a type");
  help.usage(describe, "rhecs describe TYPE");
  describe->footer(R"(Prints a stage or resource type's contract: inputs and outputs with their packet types,
parameters with type, default, range, unit and documentation.
)");
  describe->add_option("TYPE", c.type, "a stage or resource type")->option_text("TYPE");
}

/// The deepest command given, for its usage line on an error.
const CLI::App* selected(const CLI::App& app) {
  const CLI::App* at = &app;
  while (!at->get_subcommands().empty()) at = at->get_subcommands().front();
  return at;
}

std::string commandName(const CLI::App* cmd) {
  return cmd->get_parent() ? commandName(cmd->get_parent()) + " " + cmd->get_name() : "rhecs";
}

/// The message, the command's usage line, and where to read more; exit status 2.
int usageError(const CLI::App& app, const std::string& message) {
  const CLI::App* cmd = selected(app);
  const std::string help = cmd->help();
  std::cerr << "rhecs: " << message << "\n" << help.substr(0, help.find("\n\n") + 1) << "('" << commandName(cmd)
            << " --help' for more)\n";
  return kBadInput;
}

/// Runs the command that was given; all options are parsed and checked by then.
int dispatch(const CLI::App& app, const Commands& c, const BatchCommands& batch, const CalibrateCommands& calibrate) {
  auto given = [&](const char* name) { return app.got_subcommand(name); };
  auto need = [&](const std::string& value, const char* what) { return value.empty() ? usageError(app, what) : kOk; };
  if (given("run") || given("validate") || given("graph"))
    if (int bad = need(c.pipeline.file, "a pipeline FILE is needed")) return bad;
  if (given("run")) return cmdRun(c.plugin_dirs, c.pipeline, c.log);
  if (given("validate")) return cmdValidate(c.plugin_dirs, c.pipeline);
  if (given("graph")) return cmdGraph(c.plugin_dirs, c.pipeline);
  if (given("stages")) return cmdStages(c.plugin_dirs, c.verbose);
  if (given("describe")) return need(c.type, "describe takes one TYPE") ? kBadInput : cmdDescribe(c.plugin_dirs, c.type);
  if (batch.merge->parsed()) return cmdBatchMerge(c.batch);
  if (batch.report->parsed()) return cmdBatchReport(c.batch);
  if (batch.status->parsed()) return cmdBatchStatus(c.batch);
  if (c.keys.create->parsed()) return cmdKeysCreate(c.keys);
  if (given("keys")) return usageError(app, "keys needs a command: create");
  if (given("batch")) return need(c.batch.file, "a batch FILE is needed") ? kBadInput : cmdBatch(c.plugin_dirs, c.batch, c.log);
  if (calibrate.camera->parsed())
    return c.calibrate.images.empty() ? usageError(app, "calibrate camera needs IMAGES") : cmdCalibrateCamera(c.calibrate);
  if (calibrate.stereo->parsed()) return cmdCalibrateStereo(c.calibrate);
  if (calibrate.convert->parsed()) return cmdCalibrateConvert(c.calibrate);
  if (calibrate.system->parsed()) return cmdCalibrateSystem(c.calibrate);
  if (given("calibrate")) return usageError(app, "calibrate needs a command: camera, stereo, convert or system");
  if (given("help")) return std::cout << app.help(), kOk;
  return usageError(app, "a command is needed");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("", "rhecs");
  auto help = std::make_shared<Help>();
  help->label("Positionals", "Arguments");
  help->column_width(24);
  app.formatter(help);
  app.set_help_flag("-h,--help", "this help; 'rhecs COMMAND --help' for a command");
  app.set_version_flag("--version", "rhecs " RHECS_VERSION " (plugin ABI " + std::to_string(rhecs::kPluginAbiVersion) + ")",
                       "the version of rhecs and of the plugin ABI");
  app.fallthrough();  // --plugin-path after the command too
  app.require_subcommand(0, 1);
  help->usage(&app, "rhecs [--plugin-path DIR]... <command> [args]");
  app.footer(R"(Runs, checks, inspects and draws pipelines, runs batches of them, and calibrates cameras.

exit status: 0 ok, 1 the run (or its task) failed, 2 bad usage or an invalid pipeline,
128 + the signal when interrupted: 130 Ctrl-C (SIGINT), 143 SIGTERM
)");
  Commands c;
  app.add_option("--plugin-path", c.plugin_dirs, "search DIR for plugins first (repeatable;\nalso RHECS_PLUGIN_PATH=DIR:DIR)")
      ->option_text("DIR")
      ->allow_extra_args(false);
  checkPluginPathFolders(app);
  addRun(app, *help, c);
  addValidate(app, *help, c);
  addStages(app, *help, c);
  addDescribe(app, *help, c);
  addGraph(app, *help, c);
  const BatchCommands batch = addBatch(app, *help, c.batch, c.log);
  const CalibrateCommands calibrate = addCalibrate(app, *help, c.calibrate);
  addKeys(app, *help, c.keys);
  app.add_subcommand("help", "")->group("");  // `rhecs help`: the same as --help, not listed
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    return std::cout << app.help(), kOk;
  } catch (const CLI::CallForVersion&) {
    return std::cout << app.version() << "\n", kOk;
  } catch (const CLI::ExtrasError& e) {
    const std::vector<std::string> extra = app.remaining();
    if (selected(app) == &app && !extra.empty() && extra.front().rfind('-', 0) != 0)
      return usageError(app, "unknown command '" + extra.front() + "'");
    return usageError(app, e.what());
  } catch (const CLI::ParseError& e) {
    return usageError(app, e.what());
  }
  try {
    return dispatch(app, c, batch, calibrate);
  } catch (const std::exception& e) {
    std::cerr << "rhecs: internal error: " << e.what() << "\n";
    return kRunFailed;
  }
}
