#include "batch/program.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>

#include <cerrno>
#include <cstring>

#include "rhecs/text_file.hpp"

extern char** environ;

namespace rhecs {

ProgramRun runProgram(const std::vector<std::string>& argv, const std::filesystem::path& folder, const std::filesystem::path& messages,
                      bool errors_apart) {
  ProgramRun run;
  const std::string errors = messages.string() + ".err";
  posix_spawn_file_actions_t files;
  posix_spawn_file_actions_init(&files);
  posix_spawn_file_actions_addopen(&files, 1, messages.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (errors_apart) posix_spawn_file_actions_addopen(&files, 2, errors.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  else posix_spawn_file_actions_adddup2(&files, 1, 2);
  if (!folder.empty()) posix_spawn_file_actions_addchdir_np(&files, folder.c_str());
  std::vector<std::string> args = argv;
  std::vector<char*> c_args;
  for (std::string& a : args) c_args.push_back(a.data());
  c_args.push_back(nullptr);
  pid_t pid = 0;
  const int spawned = posix_spawnp(&pid, args.at(0).c_str(), &files, nullptr, c_args.data(), environ);
  posix_spawn_file_actions_destroy(&files);
  if (spawned != 0) return run.output = argv[0] + " could not be started: " + std::strerror(spawned), run;
  run.started = true;
  int status = 0;
  pid_t waited = 0;
  while ((waited = waitpid(pid, &status, 0)) < 0 && errno == EINTR) {
  }
  if (waited < 0) return run.output = argv[0] + ": " + std::strerror(errno), run;
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  const TextFile said = readTextFile(messages.string());
  run.output = said.ok() ? said.text : std::string();
  if (errors_apart) {
    const TextFile err = readTextFile(errors);
    run.errors = err.ok() ? err.text : std::string();
  }
  return run;
}

}  // namespace rhecs
