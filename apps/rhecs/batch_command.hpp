#pragma once
// `rhecs batch FILE`, `rhecs batch merge FILE RESULTS.csv...` and `rhecs batch report DIR`.
#include <string>
#include <vector>

#include "cli.hpp"

namespace rhecs::app {

struct BatchArgs {
  std::string file, output, shard;
  int jobs = 1;  ///< addBatch sets the machine's cores
  std::size_t max_runs = 0;  ///< addBatch sets kDefaultMaxRuns
  bool resume = false;
  bool mpi = false;  ///< under mpirun: rank 0 hands out the runs, the others run them
  std::string merge_file;
  std::vector<std::string> merge_results;
  std::string report_dir;
  std::string status_dir;
  bool slurm = false;  ///< submit to Slurm: a job array of shards and a merge job after it
  std::string partition, time;
  int array_max = 0, tasks = 0, cpus_per_task = 1;
};

struct BatchCommands {
  CLI::App* run = nullptr;    ///< batch
  CLI::App* merge = nullptr;  ///< batch merge
  CLI::App* report = nullptr;  ///< batch report
  CLI::App* status = nullptr;  ///< batch status
};
BatchCommands addBatch(CLI::App& app, Help& help, BatchArgs& args, LogOptions& log);

int cmdBatch(const std::vector<std::string>& plugin_dirs, const BatchArgs& args, const LogOptions& log);
int cmdBatchMerge(const BatchArgs& args);
int cmdBatchReport(const BatchArgs& args);
int cmdBatchStatus(const BatchArgs& args);

}  // namespace rhecs::app
