#include "batch_command.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <optional>
#include <thread>

#include "batch/batch.hpp"
#include "batch/mpi_batch.hpp"
#include "batch/slurm_batch.hpp"
#include "batch/plots.hpp"
#include "batch/report.hpp"
#include "rhecs/engine/interrupt.hpp"
#include "rhecs/engine/memory.hpp"

namespace rhecs::app {

namespace {

/// "I/N" with 0 <= I < N.
std::optional<std::pair<int, int>> parseShard(const std::string& text) {
  int i = -1, n = 0;
  char end = 0;
  if (std::sscanf(text.c_str(), "%d/%d%c", &i, &n, &end) != 2 || n < 1 || i < 0 || i >= n) return std::nullopt;
  return std::pair{i, n};
}

CLI::Validator check(bool (*valid)(const std::string&), std::string message) {
  return CLI::Validator([valid, message](std::string& s) { return valid(s) ? std::string() : message; }, "");
}

void addMerge(CLI::App* batch, Help& help, BatchArgs& args, BatchCommands& out) {
  out.merge = addCommand(*batch, "merge", "merge the results of shards into the batch's output");
  help.usage(out.merge, "rhecs batch merge FILE RESULTS.csv...");
  out.merge->footer(R"(Reads the results.csv of each shard and writes the whole batch's results.csv, summary.csv
and plots into the batch FILE's output, as one run of the whole batch would have. Refuses
(exit 2) an input that is not a regular file, is empty or is not a results.csv of this batch,
and never replaces the output's results.csv with one of fewer runs.
)");
  out.merge->add_option("FILE", args.merge_file, "the batch file")->option_text("FILE");
  out.merge->add_option("RESULTS.csv", args.merge_results, "a shard's results")->option_text("RESULTS.csv...");
  out.merge->add_option("--output", args.output, "write into DIR instead of the file's output")->option_text("DIR");
  out.merge->add_option("--max-runs", args.max_runs, "a batch of more runs than N is refused\n(default: " +
                                                         std::to_string(kDefaultMaxRuns) + ")")
      ->option_text("N");
}

void addStatus(CLI::App* batch, Help& help, BatchArgs& args, BatchCommands& out) {
  out.status = addCommand(*batch, "status", "say how far a batch is (on Slurm: its jobs too)");
  help.usage(out.status, "rhecs batch status DIR");
  out.status->footer(R"(Says how many of the batch's runs DIR/results.csv holds, and those its shards hold
(DIR/shards/I, as rhecs batch --slurm writes them); for a batch submitted to Slurm, its array's
tasks and its merge job as squeue sees them. "complete" once results.csv holds every run.
Exit 2 when DIR is not a batch's output folder.
)");
  out.status->add_option("DIR", args.status_dir, "the batch's output folder")->option_text("DIR");
}

/// --slurm and the options that go with it.
void addSlurm(CLI::App* run, BatchArgs& args, CLI::Option* jobs, CLI::Option* shard) {
  CLI::Option* slurm = run->add_flag("--slurm", args.slurm,
                                     "submit to Slurm: a job array (a shard per task) and a\nmerge job after it (afterok); see rhecs batch status")
                           ->excludes(jobs)
                           ->excludes(shard);
  run->add_option("--partition", args.partition, "with --slurm: the partition (default: the cluster's)")->option_text("P")->needs(slurm);
  run->add_option("--time", args.time, "with --slurm: each task's time limit, as sbatch takes it\n(30, 2:00:00, 1-00:00:00)")
      ->option_text("T")
      ->needs(slurm)
      ->check(check([](const std::string& t) { return !t.empty() && t.find_first_not_of("0123456789:-") == std::string::npos; },
                    "needs minutes, [D-]HH:MM:SS or the like"));
  auto positive = check([](const std::string& v) { return !v.empty() && v.size() < 7 && v.find_first_not_of("0123456789") == std::string::npos &&
                                                          std::atoi(v.c_str()) >= 1; },
                        "needs a whole number >= 1");
  run->add_option("--array-max", args.array_max, "with --slurm: at most K tasks at once")->option_text("K")->needs(slurm)->check(positive);
  run->add_option("--tasks", args.tasks, "with --slurm: shards (a task each; default: a run each,\nat most " +
                                             std::to_string(kSlurmMaxTasks) + ")")
      ->option_text("N")
      ->needs(slurm)
      ->check(positive);
  run->add_option("--cpus-per-task", args.cpus_per_task, "with --slurm: each task's cores and runs at a time (default 1)")
      ->option_text("C")
      ->needs(slurm)
      ->check(positive);
}

void addReport(CLI::App* batch, Help& help, BatchArgs& args, BatchCommands& out) {
  out.report = addCommand(*batch, "report", "write one HTML page of a batch's output folder");
  help.usage(out.report, "rhecs batch report DIR");
  out.report->footer(R"(Writes DIR/report.html, one self-contained page (nothing loaded from elsewhere): the batch
file as it was run (DIR/batch.yaml), the summary table (sortable by a click on a column), the
plots (their SVG inline) and the runs that were not ok, each with its reason and the end of its
log. DIR is a batch's output folder. Exit 2 when it is not one.
)");
  out.report->add_option("DIR", args.report_dir, "the batch's output folder")->option_text("DIR");
}

}  // namespace

BatchCommands addBatch(CLI::App& app, Help& help, BatchArgs& args, LogOptions& log) {
  BatchCommands out;
  out.run = addCommand(app, "batch", "run every combination of a batch file, tabulate the results");
  help.usage(out.run, "rhecs batch FILE [--jobs N] [--resume] [--shard I/N] [--output DIR] [--max-runs N] [--log-level LEVEL] [--quiet]\n"
                      "       mpirun -n N rhecs batch FILE --mpi [--resume] [--output DIR] ...\n"
                      "       rhecs batch FILE --slurm [--partition P] [--time T] [--array-max K] [--tasks N] [--cpus-per-task C]\n"
                      "       rhecs batch status DIR\n"
                      "       rhecs batch merge FILE RESULTS.csv...\n"
                      "       rhecs batch report DIR");
  out.run->footer(R"(Runs every combination of the batch FILE (a base pipeline, the axes that vary, the seeds to
repeat with, the metrics to collect; see apps/rhecs/batch/batch.hpp), each in its own engine,
N at a time. Every combination is checked before anything runs. Writes into OUTPUT:
results.csv (a row per run, as runs finish), summary.csv (per variant: median, p90, mean, std
of each metric over the seeds), the plots, and logs/run-NNNN.log (each run's own messages; NNNN
is its row in results.csv); then prints the summary. A run that fails is recorded with its
reason and the batch goes on. Ctrl-C (SIGINT) or SIGTERM stops the runs in progress (they are
not recorded, so --resume runs them again; their devices are stopped safely) and exits 130 or
143; a second signal also cuts their frames in flight short. --jobs is capped at the runs to do
and at 4 × the hardware threads. A batch of more than 100000 runs is refused (--max-runs N).

With --mpi under mpirun (OpenMPI), rank 0 hands the runs out one at a time as ranks finish
theirs and writes the same results.csv; start one rank more than the runs you want at once. A
rank that dies ends the job (mpirun's own report names it, rank 0 names the runs in flight):
every finished run is kept, and the same command with --resume runs the rest.

With --slurm it runs nothing here: it writes OUTPUT/slurm/array.sbatch (task I runs shard I of
N into OUTPUT/shards/I) and merge.sbatch, submits both (the merge with --dependency=afterok on
the array) and prints their job ids; rhecs batch status OUTPUT says how far they are. Submitted
again, each shard resumes. OUTPUT must be on a file system the cluster's nodes share.
)");
  args.jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  out.run->add_option("FILE", args.file, "the batch file")->option_text("FILE");
  CLI::Option* jobs = out.run->add_option("--jobs", args.jobs, "runs at a time (default: the machine's cores)")
      ->option_text("N")
      ->check(check([](const std::string& s) { return s.find_first_not_of("0123456789") == std::string::npos && std::atoi(s.c_str()) >= 1; },
                    "needs a whole number >= 1"));
  out.run->add_flag("--resume", args.resume, "skip the runs already in results.csv\n(a last row cut short is dropped and run again)");
  args.max_runs = kDefaultMaxRuns;
  out.run->add_option("--max-runs", args.max_runs, "refuse a batch of more runs than N\n(default: " + std::to_string(kDefaultMaxRuns) + ")")
      ->option_text("N")
      ->check(check([](const std::string& s) { return !s.empty() && s.size() < 19 && s.find_first_not_of("0123456789") == std::string::npos &&
                                                      std::atoll(s.c_str()) >= 1; },
                    "needs a whole number >= 1"));
  CLI::Option* shard = out.run->add_option("--shard", args.shard, "run only every N-th combination, from the I-th (0-based),\ne.g. one per machine")
      ->option_text("I/N")
      ->check(check([](const std::string& s) { return parseShard(s).has_value(); }, "needs I/N with 0 <= I < N"));
  out.run->add_flag("--mpi", args.mpi, "under mpirun: rank 0 keeps results.csv and hands out\nthe runs one at a time, ranks 1..N-1 run them (a run each)")
      ->excludes(jobs)
      ->excludes(shard);
  addSlurm(out.run, args, jobs, shard);
  out.run->get_option("--slurm")->excludes("--mpi");
  out.run->add_option("--output", args.output, "write into DIR instead of the file's output (a shard's own folder)")->option_text("DIR");
  log.addTo(out.run);
  addMerge(out.run, help, args, out);
  addReport(out.run, help, args, out);
  addStatus(out.run, help, args, out);
  return out;
}

namespace {

std::optional<BatchSpec> loadBatch(const std::string& file, std::size_t max_runs) {
  BatchLoad batch = loadBatchFile(file, max_runs);
  printDiagnostics(batch.errors);
  return std::move(batch.spec);
}

/// A line per finished run: a bar redrawn in place on a terminal, plain lines otherwise.
std::function<void(const BatchResult&, std::size_t, std::size_t)> progressPrinter() {
  const bool terminal = isatty(fileno(stderr));
  const auto started = std::chrono::steady_clock::now();
  return [terminal, started](const BatchResult& r, std::size_t done, std::size_t total) {
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    const double eta = elapsed / static_cast<double>(done) * static_cast<double>(total - done);
    std::vector<std::string> parts = r.run.labels;
    if (r.run.seed) parts.push_back("seed " + std::to_string(*r.run.seed));
    if (!r.worker.empty()) parts.push_back("(" + r.worker + ")");
    std::string what;
    for (const std::string& p : parts) what += (what.empty() ? "" : " ") + p;
    char line[256];
    std::snprintf(line, sizeof line, "[%zu/%zu] %s: %s%s  (ETA %.0f s)", done, total, what.c_str(), r.status.c_str(),
                  r.status == "ok" ? "" : (" - " + r.error.substr(0, 80)).c_str(), eta);
    if (!terminal) {
      std::cerr << line << "\n";
      return;
    }
    const int width = 30, filled = static_cast<int>(width * done / std::max<std::size_t>(total, 1));
    std::cerr << "\r[" << std::string(filled, '#') << std::string(width - filled, '.') << "] " << line << "\033[K" << std::flush;
    if (done == total) std::cerr << "\n";
  };
}

void printTableAndPlots(const BatchSpec& spec, const std::vector<BatchResult>& results) {
  std::cout << batchSummaryTable(spec, results);
  const BatchPlots plots = writeBatchPlots(spec, results);
  for (const std::string& file : plots.files) std::cout << "plot: " << file << "\n";
  // The runs' results and summary are whole without them: a missing plot is said, not a failure.
  for (const std::string& why : plots.problems) std::cerr << "warning: no plots: " << why << "\n";
}

}  // namespace

namespace {

/// The runs, here or (with --mpi) handed out by rank 0: the results recorded, or bad input.
std::optional<std::vector<BatchResult>> runAll(const BatchSpec& spec, const Registry& registry, const BatchOptions& options,
                                               const MpiSession* mpi) {
  BatchExecutor executor;
  if (mpi && mpi->size() > 1) executor = mpiCoordinator(*mpi, spec, options);
  if (mpi && mpi->size() == 1) options.notice("--mpi with one rank (not under mpirun -n N?): the runs run here, --jobs at a time");
  try {
    return runBatch(spec, registry, options, executor);
  } catch (const BatchInputError& e) {  // --resume with a results.csv that is not one of this batch's
    std::cerr << "rhecs: " << e.what() << "\n";
    return std::nullopt;
  }
}

void printOutcome(const BatchSpec& spec, const std::vector<BatchResult>& results, const MpiSession* mpi) {
  printTableAndPlots(spec, results);
  const auto failed = std::count_if(results.begin(), results.end(), [](const BatchResult& r) { return r.status != "ok"; });
  const auto tasks = std::count_if(results.begin(), results.end(), [](const BatchResult& r) { return r.status == "task failed"; });
  std::cout << results.size() << " runs, " << failed << " failed (" << tasks << " of them their task); " << spec.output
            << "/results.csv, summary.csv, each run's messages in logs/run-NNNN.log" << std::endl;
  // The runs are threads of this process: its peak is the batch's, the runs at once together.
  char rss[112];
  std::snprintf(rss, sizeof rss, "peak RSS %.1f MB (%s)", residentMemory().peak_mb,
                mpi && mpi->size() > 1 ? "rank 0's process: it runs none" : "the batch's process: its runs together");
  std::cout << rss << std::endl;
}

/// --slurm: the scripts written and submitted, their job ids printed.
int submitToSlurm(const BatchSpec& spec, const BatchArgs& args, const std::vector<std::string>& plugin_dirs, const LogOptions& log) {
  SlurmOptions o;
  o.max_runs = args.max_runs, o.log_level = log.quiet ? "warn" : log.level_name;
  o.partition = args.partition, o.time = args.time, o.array_max = args.array_max, o.tasks = args.tasks, o.cpus_per_task = args.cpus_per_task;
  std::error_code ec;
  o.rhecs = std::filesystem::read_symlink("/proc/self/exe", ec).string();
  for (const std::string& dir : plugin_dirs) o.plugin_args.push_back("--plugin-path=" + std::filesystem::absolute(dir).string());
  try {
    const SlurmSubmission s = submitSlurmBatch(spec, o);
    for (const std::string& note : s.notes) std::cerr << "rhecs: " << note << "\n";
    std::cout << "submitted to Slurm: array job " << s.array_job << " (" << s.tasks << " tasks"
              << (o.array_max ? ", " + std::to_string(o.array_max) + " at once" : "") << "), merge job " << s.merge_job
              << " after it; scripts and task output in " << s.folder << "\nrhecs batch status " << spec.output << "\n";
    return kOk;
  } catch (const std::exception& e) {
    std::cerr << "rhecs: the batch was not submitted: " << e.what() << "\n";
    return kRunFailed;
  }
}

}  // namespace

int cmdBatch(const std::vector<std::string>& plugin_dirs, const BatchArgs& args, const LogOptions& log) {
  std::optional<MpiSession> mpi;
  if (args.mpi) mpi.emplace();
  // Under mpirun every rank reads the batch; rank 0 alone says what is wrong with it.
  const bool speaks = !mpi || mpi->rank() == 0;
  BatchLoad batch = loadBatchFile(args.file, args.max_runs);
  if (speaks) printDiagnostics(batch.errors);
  if (!batch.ok()) return kBadInput;
  BatchSpec& spec = *batch.spec;
  if (!args.output.empty()) spec.output = args.output;
  InterruptGuard guard;  // Ctrl-C or SIGTERM: the runs in progress stop, no new one starts; a second: at once
  Registry registry;
  loadPlugins(registry, plugin_dirs);
  const std::vector<Diagnostic> problems = checkBatch(spec, registry);
  if (!problems.empty()) return speaks ? printDiagnostics(problems) : void(), kBadInput;
  BatchOptions options;
  options.jobs = args.jobs, options.resume = args.resume, options.log_level = log.level();
  if (const auto shard = parseShard(args.shard)) options.shard_index = shard->first, options.shard_count = shard->second;
  options.stop_request = &guard.flag(), options.abort_request = &guard.urgentFlag();
  options.progress = progressPrinter();
  options.notice = [](const std::string& what) { std::cerr << "rhecs: " << what << "\n"; };
  if (args.slurm) return submitToSlurm(spec, args, plugin_dirs, log);
  if (!speaks) {
    try {
      mpiWorker(*mpi, spec, registry, options);
    } catch (const std::exception& e) {  // rank 0 would wait for this rank's result forever
      std::cerr << "rhecs: " << mpi->where() << ": " << e.what() << "\n";
      mpi->abort(kRunFailed);
    }
    return guard.interrupted() ? guard.exitCode() : kOk;
  }
  const std::optional<std::vector<BatchResult>> results = runAll(spec, registry, options, mpi ? &*mpi : nullptr);
  if (!results && mpi && mpi->size() > 1) mpi->abort(kBadInput);  // the other ranks wait for runs
  if (!results) return kBadInput;
  printOutcome(spec, *results, mpi ? &*mpi : nullptr);
  if (!guard.interrupted()) return kOk;
  std::cerr << "rhecs: interrupted by " << InterruptGuard::signalName(guard.signal()) << ": " << results->size()
            << " runs in results.csv, the others run with --resume\n";
  return guard.exitCode();
}

int cmdBatchMerge(const BatchArgs& args) {
  if (args.merge_file.empty() || args.merge_results.empty()) {
    std::cerr << "rhecs: batch merge needs the batch FILE and at least one results.csv ('rhecs batch merge --help')\n";
    return kBadInput;
  }
  std::optional<BatchSpec> spec = loadBatch(args.merge_file, args.max_runs);
  if (!spec) return kBadInput;
  if (!args.output.empty()) spec->output = args.output;
  try {
    const auto results = mergeBatchResults(*spec, args.merge_results);
    printTableAndPlots(*spec, results);
    std::cout << results.size() << " runs merged into " << spec->output << "/results.csv, summary.csv\n";
  } catch (const std::exception& e) {
    std::cerr << "rhecs: " << e.what() << "\n";
    return kBadInput;
  }
  return kOk;
}

}  // namespace rhecs::app

namespace rhecs::app {

int cmdBatchReport(const BatchArgs& args) {
  if (args.report_dir.empty()) {
    std::cerr << "rhecs: batch report needs the batch's output folder DIR ('rhecs batch report --help')\n";
    return kBadInput;
  }
  try {
    const std::string page = writeBatchReport(args.report_dir);
    std::cout << "report: " << page << "\n";
    return kOk;
  } catch (const std::exception& e) {
    std::cerr << "rhecs: " << e.what() << "\n";
    return kBadInput;
  }
}

}  // namespace rhecs::app

namespace rhecs::app {

int cmdBatchStatus(const BatchArgs& args) {
  if (args.status_dir.empty()) {
    std::cerr << "rhecs: batch status needs the batch's output folder DIR ('rhecs batch status --help')\n";
    return kBadInput;
  }
  try {
    std::cout << batchProgress(args.status_dir).text;
    return kOk;
  } catch (const BatchInputError& e) {  // not a batch's folder
    std::cerr << "rhecs: " << e.what() << "\n";
    return kBadInput;
  } catch (const std::exception& e) {  // a folder it could not read
    std::cerr << "rhecs: batch status " << args.status_dir << ": " << e.what() << "\n";
    return kRunFailed;
  }
}

}  // namespace rhecs::app
