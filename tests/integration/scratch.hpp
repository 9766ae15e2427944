#pragma once
// A test executable's own scratch folder, and a file's whole text: what the tests that run the
// rhecs tool and read what it wrote share.
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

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

}  // namespace rhecs::test
