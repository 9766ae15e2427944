#pragma once
// A test executable's own scratch folder, a file's whole text, and a run of the rhecs tool: what
// the tests that run the tool and read what it wrote share.
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <optional>
#include <thread>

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

/// A TCP port on 127.0.0.1 that no one listens on now (bound to port 0, then let go); -1 when
/// the kernel gives none.
inline int freePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET, a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  const bool bound = fd >= 0 && ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
                     ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0;
  if (fd >= 0) ::close(fd);
  return bound ? ntohs(a.sin_port) : -1;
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

/// The rhecs tool running in the background (a second process: the twin, a publisher), its
/// output and errors in files under `scratch`. Killed if still running when destroyed.
class ToolProcess {
 public:
  /// `launcher` runs the tool (e.g. {"mpirun", "-n", "3"}: found on the PATH), or none.
  ToolProcess(const std::filesystem::path& scratch, const std::vector<std::string>& args, const std::string& name,
              const std::vector<std::string>& launcher = {}) {
    out_ = scratch / (name + ".out");
    err_ = scratch / (name + ".err");
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, out_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&actions, 2, err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    std::vector<std::string> all = launcher;
    all.push_back(RHECS_BINARY);
    all.insert(all.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : all) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawnp(&pid_, all[0].c_str(), &actions, nullptr, argv.data(), environ) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&actions);
  }
  ~ToolProcess() {
    if (pid_ > 0 && !exit_code_) {
      ::kill(pid_, SIGKILL);
      int status = 0;
      ::waitpid(pid_, &status, 0);
    }
  }
  ToolProcess(const ToolProcess&) = delete;
  ToolProcess& operator=(const ToolProcess&) = delete;

  /// Waits until its errors (the log) hold `text`; false if it ended or `timeout` passed first.
  bool waitForLog(const std::string& text, std::chrono::milliseconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < until) {
      if (slurp(err_).find(text) != std::string::npos) return true;
      if (finished()) return slurp(err_).find(text) != std::string::npos;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }
  /// Its exit code once it has ended (a signal's death: minus the signal), nullopt after `timeout`.
  std::optional<int> wait(std::chrono::milliseconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (!finished() && std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    return exit_code_;
  }
  void signal(int sig) const { ::kill(pid_, sig); }
  pid_t pid() const { return pid_; }
  std::string out() const { return slurp(out_); }
  std::string err() const { return slurp(err_); }

 private:
  bool finished() {
    if (exit_code_) return true;
    int status = 0;
    if (pid_ <= 0 || ::waitpid(pid_, &status, WNOHANG) != pid_) return pid_ <= 0;
    exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
    return true;
  }
  pid_t pid_ = -1;
  std::optional<int> exit_code_;
  std::filesystem::path out_, err_;
};

}  // namespace rhecs::test
