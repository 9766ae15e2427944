#pragma once
// `rhecs batch FILE` and `rhecs batch merge FILE RESULTS.csv...`.
#include <string>
#include <vector>

#include "cli.hpp"

namespace rhecs::app {

struct BatchArgs {
  std::string file, output, shard;
  int jobs = 1;  ///< addBatch sets the machine's cores
  std::size_t max_runs = 0;  ///< addBatch sets kDefaultMaxRuns
  bool resume = false;
  std::string merge_file;
  std::vector<std::string> merge_results;
};

struct BatchCommands {
  CLI::App* run = nullptr;    ///< batch
  CLI::App* merge = nullptr;  ///< batch merge
};
BatchCommands addBatch(CLI::App& app, Help& help, BatchArgs& args, LogOptions& log);

int cmdBatch(const std::vector<std::string>& plugin_dirs, const BatchArgs& args, const LogOptions& log);
int cmdBatchMerge(const BatchArgs& args);

}  // namespace rhecs::app
