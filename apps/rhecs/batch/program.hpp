#pragma once
// Another program run to its end (gnuplot for the plots, Slurm's sbatch and squeue): what the
// batch tool starts and waits for.
#include <filesystem>
#include <string>
#include <vector>

namespace rhecs {

struct ProgramRun {
  bool started = false;  ///< false: it could not be started (not installed?); `output` says why
  int exit_code = -1;    ///< its exit status; -1 when a signal ended it
  std::string output;    ///< what it wrote (its output and errors, together unless kept apart)
  std::string errors;    ///< with errors kept apart: what it wrote on stderr
  bool ok() const { return started && exit_code == 0; }
};

/// Runs argv[0] (found on the PATH) with argv[1...] in `folder` (empty: this one) and waits for
/// it; its output and errors go to the file `messages` (errors to `messages`.err when kept
/// apart), and are read back into the result.
ProgramRun runProgram(const std::vector<std::string>& argv, const std::filesystem::path& folder, const std::filesystem::path& messages,
                      bool errors_apart = false);

}  // namespace rhecs
