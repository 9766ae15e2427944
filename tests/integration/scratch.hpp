#pragma once
// A test executable's own scratch folder, a file's whole text, and a run of the rhecs tool: what
// the tests that run the tool and read what it wrote share.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace rhecs::test {

/// TMPDIR/rhecs_NAME_PID, created if missing: one per test process, so that parallel ctest
/// processes do not meet.
inline std::filesystem::path scratchDir(const std::string& name) {
  std::filesystem::path d = std::filesystem::temp_directory_path() / ("rhecs_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  return d;
}

/// The whole text of `p` ("" if it cannot be read).
inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct ToolResult {
  int exit_code = -1;
  std::string out, err;
};

/// Runs RHECS_BINARY with `args` (each quoted), its output and errors caught in files under `scratch`.
inline ToolResult runTool(const std::filesystem::path& scratch, const std::vector<std::string>& args) {
  static int counter = 0;
  const std::filesystem::path out = scratch / ("out" + std::to_string(counter)), err = scratch / ("err" + std::to_string(counter++));
  std::string command = std::string("'") + RHECS_BINARY + "'";
  for (const std::string& a : args) command += " '" + a + "'";
  command += " >'" + out.string() + "' 2>'" + err.string() + "'";
  const int status = std::system(command.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
}

}  // namespace rhecs::test
