#pragma once
// Batch: a base pipeline, what varies (named alternatives or a sweep per axis), the seeds to
// repeat each combination with, and the run summaries to collect. `rhecs batch FILE` runs every
// combination, each in its own engine (own graph, resources, seed and log file), in parallel.
//
//   base: ../sim_reach.yaml                # relative to this file
//   vary:
//     - name: law                          # named alternatives: a set of overrides each
//       alternatives:
//         pi:     { stages.control.params.k_i_per_s2: 4 }
//         p_only: { stages.control.params.k_i_per_s2: 0 }
//     - name: calibration                  # a sweep: one override path, its values
//       path: resources.world.params.calibration_error
//       values: [none, moderate, large]
//     - name: k_p
//       path: stages.control.params.k_p_per_s
//       range: [4, 16, 4]                  # from, to (inclusive), step
//   repeat: { path: resources.world.params.seed, seeds: [1, 2, 3] }   # or count: N (seeds 1..N)
//   metrics: [errors.reach_error_mm, reach.frames_to_arrive, stats.frames_per_s, stats.tip.p99_us]
//   output: results/reach                  # relative to this file
//   references:                            # optional: figures drawn across a metric's plots
//     errors.reach_error_mm: [{ value: 4, label: "paper, centre" }, { value: 6, label: "paper, edges" }]
//
// An alternative may name its own base pipeline besides its overrides, to compare pipelines
// whose graphs differ (its overrides, if any, apply to that file):
//
//   vary:
//     - name: method
//       alternatives:
//         visual_servo: { base: ../sim_reach.yaml }
//         model_based:  { base: ../sim_reach_model_based.yaml, run.frames: 120 }  # the model-based chain
//
// Only one axis may do so; the top-level `base` is then needed only for its alternatives that
// name none. Every combination loads its own base, and is checked before anything runs.
//
// OUTPUT gets results.csv (a row per run), summary.csv (a row per variant), the plots, a copy of
// the batch file (batch.yaml, for `rhecs batch report OUTPUT`), and
// logs/run-NNNN.log: each run's own log (the stages' and the engine's lines; NNNN is the run's
// index in results.csv).
#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "rhecs/engine/engine.hpp"
#include "rhecs/engine/pipeline.hpp"
#include "rhecs/engine/registry.hpp"

namespace rhecs {

struct BatchAxis {
  std::string name;
  SourceLoc loc;
  std::vector<std::string> labels;                  ///< one per choice
  std::vector<std::vector<std::string>> overrides;  ///< "path=value" per choice
  std::vector<std::string> bases;  ///< per choice: its own base pipeline (resolved), or empty: the batch's
};

/// A published figure to draw across a metric's box plots (e.g. the paper's 4 mm at the centre):
///   references: { errors.reach_error_mm: [{ value: 4, label: "paper, centre" }] }
struct BatchReference {
  std::size_t metric = 0;  ///< index into BatchSpec::metrics
  double value = 0;
  std::string label;
};

struct BatchSpec {
  std::string file;  ///< the batch file
  std::string base;  ///< the base pipeline, resolved against the batch file's folder; may be empty
                     ///< when every alternative of an axis names its own
  std::vector<BatchAxis> axes;
  std::string seed_path;  ///< empty: no repeat
  std::vector<std::int64_t> seeds;
  SourceLoc repeat_loc;
  std::vector<std::string> metrics;
  std::vector<SourceLoc> metric_locs;
  std::vector<BatchReference> references;
  std::string output;  ///< resolved against the batch file's folder
};

struct BatchLoad {
  std::optional<BatchSpec> spec;
  std::vector<Diagnostic> errors;
  bool ok() const { return spec.has_value(); }
};

/// A batch of more runs than this is refused unless `--max-runs` allows more.
constexpr std::size_t kDefaultMaxRuns = 100000;

/// Parses and checks a batch file's own structure (file:line:col for every problem), counting
/// its runs before expanding anything: more than max_runs is an error at the place (an axis or
/// the repeat) that makes the batch that large.
BatchLoad loadBatchFile(const std::string& path, std::size_t max_runs = kDefaultMaxRuns);
/// The same for a batch file's text; path names it in messages and resolves its relative paths.
BatchLoad loadBatchText(const std::string& yaml_text, const std::string& path, std::size_t max_runs = kDefaultMaxRuns);

/// One combination: a choice per axis and a seed.
struct BatchRun {
  std::size_t index = 0;
  std::vector<std::string> labels;  ///< the choice of each axis
  std::optional<std::int64_t> seed;
  std::string base;  ///< the pipeline file it loads: the batch's base or its alternative's own
  std::vector<std::string> overrides;
  std::string key() const;  ///< labels and seed, as results.csv identifies a run
};
std::vector<BatchRun> expandBatch(const BatchSpec& spec);

/// Loads every combination against the registry before anything runs: each base, and each
/// override path and value as `rhecs validate --set` would, against every base its runs load.
/// Returns the problems: those of the top-level base as they are, every other one at the batch
/// file's place of the axis that caused it, naming the axis and the choice. A metric must be one
/// a run can report: STAGE.KEY or stats.STAGE.KEY of a stage some base has (an error at the metric).
std::vector<Diagnostic> checkBatch(const BatchSpec& spec, const Registry& registry);

struct BatchResult {
  BatchRun run;
  /// "ok", "task failed" (the run did what a run does, and its task failed: a result, error says
  /// why), "failed" (a stage or the engine failed), "invalid" (did not load) or "interrupted"
  /// (stopped by a stop request: not written to results.csv, so --resume runs it)
  std::string status;
  std::string error;
  std::vector<double> metrics;  ///< per spec.metrics; NaN where the run did not report it
  double wall_s = 0;
  std::string worker;  ///< where it ran when not in this process (an MPI rank: "rank 2"); not in results.csv
  /// Its metrics are a measurement (it ran to its end, its task done or not): summaries and
  /// plots count them, so that a success rate over the seeds counts the failures.
  bool measured() const { return status == "ok" || status == "task failed"; }
};

/// A metric from a finished run: "STAGE.KEY" (the stage's summary), "stats.KEY" (frames,
/// wall_s, frames_per_s, dropped_frames) or "stats.STAGE.KEY" (frames, mean_us, p50_us,
/// p99_us, max_us, busy_s). NaN when absent.
double metricOf(const RunResult& result, const std::string& metric);

struct BatchOptions {
  int jobs = 1;                   ///< runs at a time (capped: see batchJobs)
  bool resume = false;            ///< skip runs already in results.csv
  int shard_index = 0, shard_count = 1;  ///< run every shard_count-th combination from shard_index
  LogLevel log_level = LogLevel::Info;   ///< of each run's log file
  const std::atomic<bool>* stop_request = nullptr;  ///< when set: runs in progress stop, no new one starts
  const std::atomic<bool>* abort_request = nullptr;  ///< when set: the runs in progress cut their frames in flight short
  /// Told what the batch decided on its own (jobs capped, a partial row dropped); may be empty.
  std::function<void(const std::string&)> notice;
  /// Called after each run, one call at a time.
  std::function<void(const BatchResult&, std::size_t done, std::size_t total)> progress;
};

/// The runs at a time for `jobs` asked and `runs` to do: at most the runs, and at most
/// 4 × the hardware threads (at least 2); at least 1.
int batchJobs(int jobs, std::size_t runs);

/// OUTPUT/logs/run-NNNN.log: the run's index, zero-padded to 4 digits.
std::string batchLogPath(const BatchSpec& spec, const BatchRun& run);

/// Loads and runs one combination in an engine of its own, its lines into batchLogPath(). Uses
/// options.log_level, options.stop_request and options.abort_request only. Never throws: a run
/// that cannot be run is a result "failed" with the reason.
BatchResult runBatchOne(const BatchSpec& spec, const BatchRun& run, const Registry& registry, const BatchOptions& options = {});

/// Runs the batch into spec.output, options.jobs runs at a time on a oneTBB arena of its own:
/// results.csv (one row per run, appended whole and fsync'ed as runs finish; with --resume a
/// last row cut short is dropped, and its run runs again), summary.csv (per variant: n, ok, and
/// median, p90, mean, std of each metric over its seeds) and a log per run. Returns every result
/// recorded, those read back from results.csv with --resume included (not the interrupted ones).
///
/// How the runs to do are run is the executor's: it calls record() once for each run as it
/// finishes (an interrupted one too: record drops it), one call at a time. The default runs them
/// in this process, options.jobs at a time; `--mpi` hands them out to MPI ranks (mpi_batch.hpp).
using BatchRecord = std::function<void(BatchResult)>;
using BatchExecutor = std::function<void(const std::vector<BatchRun>& todo, const BatchRecord& record)>;
std::vector<BatchResult> runBatch(const BatchSpec& spec, const Registry& registry, const BatchOptions& options,
                                  const BatchExecutor& executor = {});

/// A result as its results.csv row (one line) and back: how a run's result travels between
/// processes. The parse throws BatchInputError when the row is not one of this batch's; it also
/// takes the status "interrupted", which results.csv never holds.
std::string batchResultRow(const BatchResult& r);
BatchResult parseBatchResultRow(const BatchSpec& spec, const std::string& row);

/// The batch file as it was run, kept in its output folder (runBatch, mergeBatchResults).
inline constexpr const char* kBatchFileCopy = "batch.yaml";

/// The fields of one CSV line as results.csv and summary.csv write them (RFC 4180 quoting).
std::vector<std::string> csvSplit(const std::string& line);

/// Writes summary.csv into spec.output for these results (a temporary file, then renamed).
void writeBatchSummary(const BatchSpec& spec, const std::vector<BatchResult>& results);

/// A batch's input that is not what it must be (a results.csv that is not one): exit status 2.
struct BatchInputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// The results in a results.csv written by this batch. Throws, naming the file and what is wrong,
/// when it is not a regular file, is empty, has another batch's header, or a row is not one
/// (its line, and the column of a field that is not a number).
std::vector<BatchResult> readBatchResults(const BatchSpec& spec, const std::string& results_csv);

/// Merges the results.csv of shards (`rhecs batch merge`): one row per run, into spec.output's
/// results.csv and summary.csv (each written to a temporary file, then renamed). Throws when a
/// file is not a results.csv of this batch (see readBatchResults), and when the output's
/// results.csv already holds more runs than the merge would (it is then left as it is).
std::vector<BatchResult> mergeBatchResults(const BatchSpec& spec, const std::vector<std::string>& results_csvs);

/// The per-variant summary of results, as a table a person can read.
std::string batchSummaryTable(const BatchSpec& spec, const std::vector<BatchResult>& results);

}  // namespace rhecs
