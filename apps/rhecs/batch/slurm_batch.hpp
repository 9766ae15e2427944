#pragma once
// `rhecs batch FILE --slurm`: the batch as a Slurm job array, one shard per task (task I runs
// `rhecs batch FILE --shard I/N --resume` into OUTPUT/shards/I), and a merge job that Slurm
// starts once every task has ended well (--dependency=afterok) and that writes the batch's
// results.csv, summary.csv and plots into OUTPUT, as one run of the whole batch would have.
// `rhecs batch status OUTPUT` says how far it is. Submitted again, the same batch carries on:
// each shard resumes from what it recorded.
//
// OUTPUT/slurm/ holds what was submitted: array.sbatch and merge.sbatch (scripts a person can
// read and submit by hand), jobs (the job ids), and each task's output (task-I.out, merge.out).
#include <string>
#include <vector>

#include "batch/batch.hpp"

namespace rhecs {

struct SlurmOptions {
  std::string partition;  ///< empty: the cluster's default
  std::string time;       ///< each task's time limit, as sbatch --time takes it; empty: the partition's
  int array_max = 0;      ///< tasks running at once (sbatch --array=...%K); 0: as many as Slurm gives
  int tasks = 0;          ///< shards, a task each; 0: one per run, at most kSlurmMaxTasks
  int cpus_per_task = 1;  ///< each task's cores: its runs at a time (--jobs)
  std::string rhecs;      ///< the rhecs program the tasks run (absolute)
  std::vector<std::string> plugin_args;  ///< --plugin-path=DIR options the tasks pass on
  std::size_t max_runs = kDefaultMaxRuns;  ///< passed on to the tasks and the merge
  std::string log_level = "info";          ///< of each run's log file, passed on
};

/// Slurm's default MaxArraySize is 1001 (task indices 0..1000).
inline constexpr int kSlurmMaxTasks = 1000;

struct SlurmSubmission {
  std::string array_job, merge_job;  ///< Slurm's job ids
  int tasks = 0;
  std::string folder;  ///< OUTPUT/slurm
  std::vector<std::string> notes;  ///< what it did besides (a held merge of the last submission cancelled)
};

/// A batch that Slurm could not take (sbatch missing or refusing): exit status 1, its reason.
struct SlurmError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Writes the scripts and submits them (sbatch --parsable): the array, then the merge after it.
/// When the merge cannot be submitted, the array is cancelled (scancel) before the throw. A
/// batch submitted before: refused while its array still has tasks queued; its merge, if still
/// held, cancelled. Refuses an output path or a partition an #SBATCH line cannot hold.
SlurmSubmission submitSlurmBatch(const BatchSpec& spec, const SlurmOptions& options);

/// The text of an sbatch script for the array, or for the merge: exposed for the tests.
std::string slurmArrayScript(const BatchSpec& spec, const SlurmOptions& options, int tasks);
std::string slurmMergeScript(const BatchSpec& spec, const SlurmOptions& options);

/// How far a batch's output folder is: its runs recorded (in results.csv, or in its shards'),
/// and, for a batch on Slurm, its jobs as squeue sees them. Throws BatchInputError when the
/// folder is not a batch's output.
struct BatchProgress {
  std::size_t runs = 0;      ///< the batch's
  std::size_t recorded = 0;  ///< in OUTPUT/results.csv
  std::size_t in_shards = 0;  ///< in OUTPUT/shards/*/results.csv
  bool complete() const { return runs > 0 && recorded == runs; }
  std::string text;  ///< what `rhecs batch status` prints
};
BatchProgress batchProgress(const std::string& output_dir);

}  // namespace rhecs
