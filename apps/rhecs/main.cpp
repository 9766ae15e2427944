// rhecs: run, check, inspect and draw pipelines.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <thread>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "describe.hpp"
#include "batch/plots.hpp"
#include "batch/batch.hpp"
#include "rhecs/engine/engine.hpp"
#include "rhecs/engine/interrupt.hpp"
#include "rhecs/engine/pipeline.hpp"
#include "rhecs/engine/registry.hpp"

namespace {

constexpr int kOk = 0, kRunFailed = 1, kBadInput = 2, kInterrupted = 130;

const char* kUsage = R"(usage: rhecs [--plugin-path DIR]... <command> [args]

commands:
  run FILE [--set path=value]... [--frames N] [--stats FILE]   run a pipeline
  validate FILE [--set path=value]...                          check a pipeline, report every problem
  stages [-v]                                                  list stage and resource types (-v: plugin load report)
  describe TYPE                                                ports, parameters, defaults, ranges, docs of a type
  graph FILE [--set path=value]...                             Graphviz dot of a pipeline (rhecs graph f.yaml | dot -Tpng)
  batch FILE [--jobs N] [--resume] [--shard I/N] [--output DIR]   run every combination of a batch file, tabulate the results
  batch merge FILE RESULTS.csv...                              merge the results of shards into the batch's output

options:
  --plugin-path DIR   search DIR for plugins first (repeatable; also RHECS_PLUGIN_PATH=DIR:DIR)
  -h, --help          this help; 'rhecs COMMAND --help' for a command

exit status: 0 ok, 1 the run failed, 2 bad usage or an invalid pipeline, 130 interrupted (Ctrl-C)
)";

const char* kRunHelp = R"(usage: rhecs run FILE [--set path=value]... [--frames N] [--stats FILE]

Runs the pipeline FILE to its end (run.frames, the source's end, or Ctrl-C), then prints a
table of per-stage statistics and the stages' summaries.

  --set path=value  override anything in the file before it is checked, e.g.
                    --set stages.noisy.params.sigma=0.5   --set run.clock=realtime
                    paths: name, run.KEY, stages.NAME.type, stages.NAME.params.KEY,
                    stages.NAME.in.PORT, resources.NAME.type, resources.NAME.params.KEY;
                    an empty value removes: stages.x.in.b= disconnects, params.k= restores the default
  --frames N        same as --set run.frames=N
  --stats FILE      also write the statistics as JSON to FILE
)";

const char* kBatchHelp = R"(usage: rhecs batch FILE [--jobs N] [--resume] [--shard I/N] [--output DIR]
       rhecs batch merge FILE RESULTS.csv...

Runs every combination of the batch FILE (a base pipeline, the axes that vary, the seeds to
repeat with, the metrics to collect; see apps/rhecs/batch/batch.hpp), each in its own
engine, N at a time. Every combination is checked before anything runs. Writes OUTPUT/results.csv
(a row per run, as runs finish) and OUTPUT/summary.csv (per variant: median, p90, mean, std of each
metric over the seeds), and prints the summary. A run that fails is recorded and the batch goes on.

  --jobs N      runs at a time (default: the machine's cores)
  --resume      skip the runs already in results.csv
  --shard I/N   run only every N-th combination, from the I-th (0-based), e.g. one per machine
  --output DIR  write into DIR instead of the file's output (a shard's own folder)

merge reads the results.csv of each shard and writes the whole batch's results.csv and
summary.csv into the file's output, as one run of the whole batch would have.
)";

const char* kValidateHelp = R"(usage: rhecs validate FILE [--set path=value]...

Checks FILE against the installed stage contracts without running it, and prints every
problem as file:line:col: message. Exit status 0 if valid, 2 if not.
)";

const char* kStagesHelp = R"(usage: rhecs stages [-v]

Lists every stage and resource type the plugins provide. -v also shows the plugin search
path and, for each file found, whether it loaded and why not.
)";

const char* kDescribeHelp = R"(usage: rhecs describe TYPE

Prints a stage or resource type's contract: inputs and outputs with their packet types,
parameters with type, default, range, unit and documentation.
)";

const char* kGraphHelp = R"(usage: rhecs graph FILE [--set path=value]...

Prints the pipeline as a Graphviz dot graph; edges carry the port names and packet types.
  rhecs graph pipelines/x.yaml | dot -Tpng -o x.png
)";

struct Args {
  std::vector<std::string> plugin_dirs;
  std::string command;
  std::vector<std::string> rest;
};

int usageError(const std::string& message, const char* help = kUsage) {
  std::cerr << "rhecs: " << message << "\n\n" << help;
  return kBadInput;
}

bool wantsHelp(const std::vector<std::string>& rest) {
  for (auto& a : rest)
    if (a == "-h" || a == "--help") return true;
  return false;
}

struct PipelineArgs {
  std::string file, stats_file;
  std::vector<std::string> overrides;
  bool ok = false;
};

PipelineArgs parsePipelineArgs(const std::vector<std::string>& rest, bool allow_run_options, const char* help) {
  PipelineArgs p;
  for (std::size_t i = 0; i < rest.size(); ++i) {
    const std::string& a = rest[i];
    auto value = [&](const char* opt) -> const std::string* {
      if (i + 1 >= rest.size()) {
        usageError(std::string(opt) + " needs a value", help);
        return nullptr;
      }
      return &rest[++i];
    };
    if (a == "--set") {
      auto v = value("--set");
      if (!v) return p;
      p.overrides.push_back(*v);
    } else if (a.rfind("--set=", 0) == 0) {
      p.overrides.push_back(a.substr(6));
    } else if (allow_run_options && a == "--frames") {
      auto v = value("--frames");
      if (!v) return p;
      p.overrides.push_back("run.frames=" + *v);
    } else if (allow_run_options && a == "--stats") {
      auto v = value("--stats");
      if (!v) return p;
      p.stats_file = *v;
    } else if (!a.empty() && a[0] == '-') {
      usageError("unknown option '" + a + "'", help);
      return p;
    } else if (p.file.empty()) {
      p.file = a;
    } else {
      usageError("unexpected argument '" + a + "' (one pipeline file at a time)", help);
      return p;
    }
  }
  if (p.file.empty()) {
    usageError("a pipeline FILE is needed", help);
    return p;
  }
  p.ok = true;
  return p;
}

void loadPlugins(rhecs::Registry& registry, const Args& args, bool report_problems) {
  auto report = registry.loadPlugins(rhecs::pluginSearchPath(args.plugin_dirs));
  if (report_problems && report.problemCount())
    std::cerr << rhecs::app::describeLoadReport(report, false) << "(details: rhecs stages -v)\n";
}

std::optional<rhecs::Pipeline> load(const PipelineArgs& p, const rhecs::Registry& registry) {
  rhecs::PipelineLoad loaded = rhecs::loadPipelineFile(p.file, registry, p.overrides);
  if (loaded.ok()) return std::move(loaded.pipeline);
  for (auto& d : loaded.errors) std::cerr << d.loc.str() << ": error: " << d.message << "\n";
  std::cerr << loaded.errors.size() << (loaded.errors.size() == 1 ? " error" : " errors") << " in " << p.file << "\n";
  return std::nullopt;
}

int cmdRun(const Args& args) {
  if (wantsHelp(args.rest)) return std::cout << kRunHelp, kOk;
  PipelineArgs p = parsePipelineArgs(args.rest, true, kRunHelp);
  if (!p.ok) return kBadInput;
  // From here on Ctrl-C stops cleanly, even while plugins load: the run then ends at once.
  rhecs::InterruptGuard guard;
  rhecs::Registry registry;
  loadPlugins(registry, args, true);
  auto pipeline = load(p, registry);
  if (!pipeline) return kBadInput;
  rhecs::Engine engine(*pipeline);
  std::cerr << "rhecs: running " << pipeline->name << " (" << p.file << "); Ctrl-C stops cleanly" << std::endl;
  rhecs::RunResult result = engine.run(&guard.flag());
  std::cout << result.stats.table();
  if (!p.stats_file.empty()) {
    std::ofstream out(p.stats_file);
    out << result.stats.json();
    if (!out) {
      std::cerr << "rhecs: cannot write statistics to '" << p.stats_file << "'\n";
      if (result.status == rhecs::RunStatus::Completed) return kRunFailed;
    }
  }
  switch (result.status) {
    case rhecs::RunStatus::Completed: return kOk;
    case rhecs::RunStatus::Interrupted:
      std::cerr << "rhecs: interrupted after " << result.stats.frames << " frames; devices stopped safely\n";
      return kInterrupted;
    case rhecs::RunStatus::TaskFailed:
      std::cerr << "rhecs: the task failed: " << result.error << "\n";
      return kRunFailed;
    case rhecs::RunStatus::Failed:
      std::cerr << "rhecs: " << result.error << "\n";
      return kRunFailed;
  }
  return kRunFailed;
}

/// The common part of commands that take a pipeline file: arguments, plugins, validation.
std::optional<rhecs::Pipeline> loadForCommand(const Args& args, const char* help, rhecs::Registry& registry,
                                              PipelineArgs& p) {
  p = parsePipelineArgs(args.rest, false, help);
  if (!p.ok) return std::nullopt;
  loadPlugins(registry, args, true);
  return load(p, registry);
}

int cmdValidate(const Args& args) {
  if (wantsHelp(args.rest)) return std::cout << kValidateHelp, kOk;
  rhecs::Registry registry;
  PipelineArgs p;
  auto pipeline = loadForCommand(args, kValidateHelp, registry, p);
  if (!pipeline) return kBadInput;
  std::cout << p.file << ": ok (" << pipeline->stages.size() << " stages, " << pipeline->resources.size()
            << " resources)\n";
  return kOk;
}

int cmdGraph(const Args& args) {
  if (wantsHelp(args.rest)) return std::cout << kGraphHelp, kOk;
  rhecs::Registry registry;
  PipelineArgs p;
  auto pipeline = loadForCommand(args, kGraphHelp, registry, p);
  if (!pipeline) return kBadInput;
  std::cout << rhecs::toDot(*pipeline);
  return kOk;
}

int cmdStages(const Args& args) {
  if (wantsHelp(args.rest)) return std::cout << kStagesHelp, kOk;
  bool verbose = false;
  for (auto& a : args.rest) {
    if (a == "-v" || a == "--verbose") verbose = true;
    else return usageError("unknown argument '" + a + "'", kStagesHelp);
  }
  rhecs::Registry registry;
  auto report = registry.loadPlugins(rhecs::pluginSearchPath(args.plugin_dirs));
  if (verbose) std::cout << rhecs::app::describeLoadReport(report, true) << "\n";
  else if (report.problemCount()) std::cerr << rhecs::app::describeLoadReport(report, false) << "(details: rhecs stages -v)\n";
  std::cout << "Stage types:\n";
  for (auto& name : registry.stageTypes()) {
    const auto* t = registry.findStage(name);
    std::cout << "  " << name << std::string(name.size() < 30 ? 30 - name.size() : 1, ' ') << t->contract.doc() << "\n";
  }
  std::cout << "Resource types:\n";
  for (auto& name : registry.resourceTypes()) {
    const auto* t = registry.findResource(name);
    std::cout << "  " << name << std::string(name.size() < 30 ? 30 - name.size() : 1, ' ') << t->contract.doc() << "\n";
  }
  return kOk;
}

int cmdDescribe(const Args& args) {
  if (wantsHelp(args.rest)) return std::cout << kDescribeHelp, kOk;
  if (args.rest.size() != 1) return usageError("describe takes one TYPE", kDescribeHelp);
  rhecs::Registry registry;
  loadPlugins(registry, args, true);
  const std::string& name = args.rest[0];
  if (auto* s = registry.findStage(name)) return std::cout << rhecs::app::describeStage(*s), kOk;
  if (auto* r = registry.findResource(name)) return std::cout << rhecs::app::describeResource(*r), kOk;
  std::vector<std::string> all = registry.stageTypes();
  for (auto& r : registry.resourceTypes()) all.push_back(r);
  std::cerr << "rhecs: no stage or resource type '" << name << "'";
  std::vector<std::string> close;
  for (auto& c : all) {  // a cheap "did you mean": shared prefix or substring
    if (c.find(name) != std::string::npos || name.find(c) != std::string::npos) close.push_back(c);
  }
  if (!close.empty()) {
    std::cerr << "; did you mean:";
    for (auto& c : close) std::cerr << " " << c;
  }
  std::cerr << " ('rhecs stages' lists them all)\n";
  return kBadInput;
}

int cmdBatch(const Args& args) {
  if (wantsHelp(args.rest)) return std::cout << kBatchHelp, kOk;
  if (!args.rest.empty() && args.rest[0] == "merge") {
    if (args.rest.size() < 3) return usageError("batch merge needs the batch FILE and at least one results.csv", kBatchHelp);
    const rhecs::BatchLoad batch = rhecs::loadBatchFile(args.rest[1]);
    if (!batch.ok()) {
      for (auto& d : batch.errors) std::cerr << d.loc.str() << ": error: " << d.message << "\n";
      return kBadInput;
    }
    try {
      const auto results = rhecs::mergeBatchResults(*batch.spec, {args.rest.begin() + 2, args.rest.end()});
      for (const std::string& png : rhecs::app::writeBatchPlots(*batch.spec, results)) std::cout << "plot: " << png << "\n";
      std::cout << rhecs::batchSummaryTable(*batch.spec, results) << results.size() << " runs merged into "
                << batch.spec->output << "/results.csv, summary.csv\n";
    } catch (const std::exception& e) {
      std::cerr << "rhecs: " << e.what() << "\n";
      return kBadInput;
    }
    return kOk;
  }
  std::string file, output;
  rhecs::BatchOptions options;
  options.jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  for (std::size_t i = 0; i < args.rest.size(); ++i) {
    const std::string& a = args.rest[i];
    auto value = [&]() -> const std::string* { return i + 1 < args.rest.size() ? &args.rest[++i] : nullptr; };
    if (a == "--jobs") {
      const std::string* v = value();
      if (!v || std::atoi(v->c_str()) < 1) return usageError("--jobs needs a whole number >= 1", kBatchHelp);
      options.jobs = std::atoi(v->c_str());
    } else if (a == "--output") {
      const std::string* v = value();
      if (!v) return usageError("--output needs a folder", kBatchHelp);
      output = *v;
    } else if (a == "--resume") {
      options.resume = true;
    } else if (a == "--shard") {
      const std::string* v = value();
      int si = -1, sn = 0;
      if (!v || std::sscanf(v->c_str(), "%d/%d", &si, &sn) != 2 || sn < 1 || si < 0 || si >= sn)
        return usageError("--shard needs I/N with 0 <= I < N", kBatchHelp);
      options.shard_index = si, options.shard_count = sn;
    } else if (!a.empty() && a[0] == '-') {
      return usageError("unknown option '" + a + "'", kBatchHelp);
    } else if (file.empty()) {
      file = a;
    } else {
      return usageError("unexpected argument '" + a + "'", kBatchHelp);
    }
  }
  if (file.empty()) return usageError("a batch FILE is needed", kBatchHelp);
  rhecs::BatchLoad batch = rhecs::loadBatchFile(file);
  if (!batch.ok()) {
    for (auto& d : batch.errors) std::cerr << d.loc.str() << ": error: " << d.message << "\n";
    return kBadInput;
  }
  if (!output.empty()) batch.spec->output = output;
  rhecs::Registry registry;
  loadPlugins(registry, args, true);
  const auto problems = rhecs::checkBatch(*batch.spec, registry);
  if (!problems.empty()) {
    for (auto& d : problems) std::cerr << d.loc.str() << ": error: " << d.message << "\n";
    return kBadInput;
  }
  const bool terminal = isatty(fileno(stderr));
  const auto started = std::chrono::steady_clock::now();
  options.progress = [&](const rhecs::BatchResult& r, std::size_t done, std::size_t total) {
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    const double eta = elapsed / static_cast<double>(done) * static_cast<double>(total - done);
    std::string what;
    for (const auto& l : r.run.labels) what += l + " ";
    if (r.run.seed) what += "seed " + std::to_string(*r.run.seed);
    char line[256];
    std::snprintf(line, sizeof line, "[%zu/%zu] %s: %s%s  (ETA %.0f s)", done, total, what.c_str(), r.status.c_str(),
                  r.status == "ok" ? "" : (" - " + r.error.substr(0, 80)).c_str(), eta);
    if (terminal) {
      const int width = 30, filled = static_cast<int>(width * done / std::max<std::size_t>(total, 1));
      std::cerr << "\r[" << std::string(filled, '#') << std::string(width - filled, '.') << "] " << line << "\033[K" << std::flush;
      if (done == total) std::cerr << "\n";
    } else {
      std::cerr << line << "\n";
    }
  };
  // The stages' own messages (a task's phases, an evaluation's lines) from runs in parallel go to
  // OUTPUT/stages.log, not between the progress lines; the table comes after, on stdout again.
  std::filesystem::create_directories(batch.spec->output);
  const std::string stage_log = batch.spec->output + "/stages.log";
  std::fflush(stdout);
  const int saved_stdout = dup(fileno(stdout));
  FILE* log = std::fopen(stage_log.c_str(), "w");
  if (log) dup2(fileno(log), fileno(stdout));
  std::vector<rhecs::BatchResult> results;
  try {
    results = rhecs::runBatch(*batch.spec, registry, options);
  } catch (...) {
    std::fflush(stdout), dup2(saved_stdout, fileno(stdout));
    throw;
  }
  std::fflush(stdout);
  if (log) dup2(saved_stdout, fileno(stdout)), std::fclose(log);
  close(saved_stdout);
  std::cout << rhecs::batchSummaryTable(*batch.spec, results);
  for (const std::string& png : rhecs::app::writeBatchPlots(*batch.spec, results)) std::cout << "plot: " << png << "\n";
  std::size_t failed = 0;
  for (const auto& r : results) failed += r.status != "ok";
  std::cout << results.size() << " runs, " << failed << " failed; " << batch.spec->output
            << "/results.csv, summary.csv (the stages' messages: stages.log)\n";
  return kOk;
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  int i = 1;
  for (; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--plugin-path") {
      if (i + 1 >= argc) return usageError("--plugin-path needs a directory");
      args.plugin_dirs.push_back(argv[++i]);
    } else if (a.rfind("--plugin-path=", 0) == 0) {
      args.plugin_dirs.push_back(a.substr(14));
    } else if (a == "-h" || a == "--help" || a == "help") {
      std::cout << kUsage;
      return kOk;
    } else if (!a.empty() && a[0] == '-') {
      return usageError("unknown option '" + a + "'");
    } else {
      args.command = a;
      ++i;
      break;
    }
  }
  for (; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--plugin-path" && i + 1 < argc) args.plugin_dirs.push_back(argv[++i]);
    else if (a.rfind("--plugin-path=", 0) == 0) args.plugin_dirs.push_back(a.substr(14));
    else args.rest.push_back(a);
  }
  if (args.command.empty()) return usageError("a command is needed");
  try {
    if (args.command == "run") return cmdRun(args);
    if (args.command == "validate") return cmdValidate(args);
    if (args.command == "stages") return cmdStages(args);
    if (args.command == "describe") return cmdDescribe(args);
    if (args.command == "graph") return cmdGraph(args);
    if (args.command == "batch") return cmdBatch(args);
  } catch (const std::exception& e) {
    std::cerr << "rhecs: internal error: " << e.what() << "\n";
    return kRunFailed;
  }
  return usageError("unknown command '" + args.command + "'");
}
