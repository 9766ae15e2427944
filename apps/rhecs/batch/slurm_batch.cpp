#include "batch/slurm_batch.hpp"

#include <algorithm>
#include <filesystem>
#include <map>
#include <regex>
#include <sstream>
#include <unistd.h>

#include "batch/program.hpp"
#include "rhecs/engine/output_file.hpp"
#include "rhecs/text_file.hpp"

namespace rhecs {

namespace fs = std::filesystem;

namespace {

/// A word for bash: single-quoted, a quote inside written '\''.
std::string quoted(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string absolute(const std::string& path) { return fs::absolute(path).lexically_normal().string(); }

int tasksFor(const BatchSpec& spec, const SlurmOptions& options) {
  const int runs = static_cast<int>(std::min<std::size_t>(expandBatch(spec).size(), kSlurmMaxTasks));
  return std::max(1, options.tasks > 0 ? std::min(options.tasks, runs) : runs);
}

/// The #SBATCH lines both jobs share.
std::string sbatchHeader(const SlurmOptions& options, const std::string& name, const std::string& output) {
  std::string h = "#!/bin/bash\n#SBATCH --job-name=" + name + "\n#SBATCH --output=" + output + "\n";
  if (!options.partition.empty()) h += "#SBATCH --partition=" + options.partition + "\n";
  if (!options.time.empty()) h += "#SBATCH --time=" + options.time + "\n";
  return h;
}

/// The batch file's name, in the letters a job name may hold.
std::string jobName(const BatchSpec& spec) {
  std::string name = "rhecs-" + fs::path(spec.file).stem().string();
  for (char& c : name)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_' && c != '.') c = '_';
  return name;
}

std::string rhecsCommand(const SlurmOptions& options) {
  std::string c = "exec " + quoted(options.rhecs);
  for (const std::string& p : options.plugin_args) c.append(1, ' ').append(quoted(p));
  return c;
}

/// What the tasks and the merge pass on of this command's options.
std::string passedOn(const SlurmOptions& options) {
  std::string s;
  if (options.max_runs != kDefaultMaxRuns) s += " --max-runs " + std::to_string(options.max_runs);
  return s;
}

/// The job id sbatch --parsable printed on its output ("ID" or "ID;CLUSTER"), or empty.
std::string jobId(const std::string& output) {
  static const std::regex id(R"(^\s*(\d+)(?:;\S+)?\s*$)");
  std::smatch m;
  return std::regex_search(output, m, id) ? m[1].str() : std::string();
}

std::string trimmed(std::string s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
  return s;
}

std::string submit(const std::vector<std::string>& argv, const fs::path& folder, const std::string& what) {
  // Its output apart from its errors: a warning printed after the id must not hide it.
  const ProgramRun run = runProgram(argv, folder, folder / "sbatch.out", true);
  const std::string id = run.ok() ? jobId(run.output) : std::string();
  if (id.empty())
    throw SlurmError("sbatch did not take the " + what + (run.started ? "" : " (Slurm's sbatch is needed: Debian's slurm-client)") + ": " +
                     trimmed(run.output + run.errors));
  return id;
}

/// What sbatch's #SBATCH lines cannot hold: a value with a space, a quote or a % (a file name
/// pattern there), a partition that is not a name.
void checkForSbatch(const BatchSpec& spec, const SlurmOptions& options) {
  const std::string out = absolute(spec.output);
  if (out.find_first_of(" \t\n\"'%") != std::string::npos)
    throw SlurmError("the output folder " + out + " has a space, a quote or a % in its path, which sbatch's --output cannot hold: "
                     "give --output DIR without them");
  static const std::regex name(R"(^[A-Za-z0-9_.,-]+$)");
  if (!options.partition.empty() && !std::regex_match(options.partition, name))
    throw SlurmError("--partition '" + options.partition + "' is not a partition's name (letters, digits, _ . , -)");
}

/// "key value" lines.
std::map<std::string, std::string> readJobs(const fs::path& file) {
  std::map<std::string, std::string> out;
  std::istringstream in(readTextFile(file.string()).text);
  for (std::string line; std::getline(in, line);)
    if (const auto sp = line.find(' '); sp != std::string::npos) out[line.substr(0, sp)] = line.substr(sp + 1);
  return out;
}

/// Tasks a squeue line names: "7_3" is one, "7_[3-11%2]" or "7_[1,4-5]" several.
std::size_t tasksNamed(const std::string& id) {
  const auto open = id.find('[');
  if (open == std::string::npos) return 1;
  std::string list = id.substr(open + 1, id.find_first_of("%]", open) - open - 1);
  std::size_t n = 0;
  std::istringstream in(list);
  for (std::string part; std::getline(in, part, ',');) {
    const auto dash = part.find('-');
    n += dash == std::string::npos ? 1 : std::stoul(part.substr(dash + 1)) - std::stoul(part.substr(0, dash)) + 1;
  }
  return n;
}

/// The batch's two jobs as squeue sees them.
struct QueueState {
  bool known = false;  ///< squeue answered
  std::string why;     ///< when it did not
  std::map<std::string, std::size_t> tasks;  ///< the array's tasks in the queue, by state
  std::string merge_state;                   ///< empty: not in the queue
};

QueueState queueOf(const std::string& array, const std::string& merge) {
  QueueState q;
  const fs::path out = fs::temp_directory_path() / ("rhecs-squeue-" + std::to_string(::getpid()) + ".out");
  const ProgramRun run = runProgram({"squeue", "-h", "-j", array + "," + merge, "-o", "%i|%T|%r"}, {}, out, true);
  std::error_code ec;
  fs::remove(out, ec), fs::remove(out.string() + ".err", ec);
  if (!run.ok()) return q.why = trimmed(run.output + run.errors), q;
  q.known = true;
  std::istringstream in(run.output);
  for (std::string line; std::getline(in, line);) {
    const auto a = line.find('|'), b = line.rfind('|');
    if (a == std::string::npos || a == b) continue;
    const std::string id = line.substr(0, a), state = line.substr(a + 1, b - a - 1), reason = line.substr(b + 1);
    if (id == merge) q.merge_state = state + (reason.empty() || reason == "None" ? "" : " (" + reason + ")");
    else if (id.rfind(array + "_", 0) == 0 || id == array) q.tasks[state] += tasksNamed(id);
  }
  return q;
}

std::string valueOf(const std::map<std::string, std::string>& jobs, const std::string& key) {
  const auto it = jobs.find(key);
  return it == jobs.end() ? std::string() : it->second;
}

/// What `status` says of the jobs.
std::string queueText(const std::map<std::string, std::string>& jobs, const fs::path& folder) {
  const std::string array = valueOf(jobs, "array"), merge = valueOf(jobs, "merge");
  const QueueState q = queueOf(array, merge);
  if (!q.known) return "  squeue could not say (" + q.why + ")\n";
  std::string s = "  slurm: array job " + array + " (" + valueOf(jobs, "tasks") + " tasks): ";
  if (q.tasks.empty()) s += "all ended (none in the queue)";
  for (auto it = q.tasks.begin(); it != q.tasks.end(); ++it)
    s += (it == q.tasks.begin() ? "" : ", ") + std::to_string(it->second) + " " + it->first;
  s += "; merge job " + merge + ": " + (q.merge_state.empty() ? "not in the queue (ended)" : q.merge_state) + "\n";
  if (q.merge_state.find("DependencyNeverSatisfied") != std::string::npos)
    s += "  a task ended badly (its output: " + (folder / "task-I.out").string() +
         "); submit the batch again with --slurm: each shard resumes\n";
  return s;
}

/// Before a batch is submitted again: its array must be out of the queue (two tasks on one
/// shard's results.csv would interleave), and a merge still held for it is cancelled.
void settlePrevious(const fs::path& folder, std::vector<std::string>& notes) {
  std::error_code ec;
  if (!fs::is_regular_file(folder / "jobs", ec)) return;
  const auto jobs = readJobs(folder / "jobs");
  const std::string array = valueOf(jobs, "array"), merge = valueOf(jobs, "merge");
  const QueueState q = queueOf(array, merge);
  if (!q.known) throw SlurmError("squeue could not say whether the batch's last jobs are still queued (" + q.why + ")");
  std::size_t queued = 0;
  for (const auto& [state, n] : q.tasks) queued += n;
  if (queued)
    throw SlurmError("this batch's array job " + array + " still has " + std::to_string(queued) +
                     " tasks in the queue: wait for it, or scancel " + array + ", then submit again");
  if (!q.merge_state.empty()) {
    runProgram({"scancel", merge}, folder, folder / "scancel.out");
    notes.push_back("the last submission's merge job " + merge + " (" + q.merge_state + ") was cancelled; a new one follows");
  }
}

}  // namespace

std::string slurmArrayScript(const BatchSpec& spec, const SlurmOptions& options, int tasks) {
  const std::string out = absolute(spec.output);
  std::string s = sbatchHeader(options, jobName(spec), out + "/slurm/task-%a.out");
  s += "#SBATCH --array=0-" + std::to_string(tasks - 1) + (options.array_max > 0 ? "%" + std::to_string(options.array_max) : "") + "\n";
  s += "#SBATCH --cpus-per-task=" + std::to_string(options.cpus_per_task) + "\n";
  s += "# Written by rhecs batch --slurm. Task I runs shard I of " + std::to_string(tasks) +
       " of the batch into its own folder; --resume:\n# a task run again (requeued, or the batch submitted again) runs only what "
       "its shard has not recorded.\n";
  s += rhecsCommand(options) + " batch " + quoted(absolute(spec.file)) + " --shard \"$SLURM_ARRAY_TASK_ID/" + std::to_string(tasks) +
       "\" --output " + quoted(out + "/shards/") + "\"$SLURM_ARRAY_TASK_ID\" --jobs " + std::to_string(options.cpus_per_task) +
       " --resume --log-level " + options.log_level + passedOn(options) + "\n";
  return s;
}

std::string slurmMergeScript(const BatchSpec& spec, const SlurmOptions& options) {
  const std::string out = absolute(spec.output);
  std::string s = sbatchHeader(options, jobName(spec) + "-merge", out + "/slurm/merge.out");
  s += "# Written by rhecs batch --slurm: submitted with --dependency=afterok on the array, so that it runs\n"
       "# once every task has ended well; it writes the batch's results.csv, summary.csv and plots.\n";
  s += rhecsCommand(options) + " batch merge " + quoted(absolute(spec.file)) + " --output " + quoted(out) + passedOn(options) + " " +
       quoted(out + "/shards") + "/*/results.csv\n";
  return s;
}

SlurmSubmission submitSlurmBatch(const BatchSpec& spec, const SlurmOptions& options) {
  checkForSbatch(spec, options);
  SlurmSubmission s;
  s.tasks = tasksFor(spec, options);
  const fs::path folder = fs::path(absolute(spec.output)) / "slurm";
  fs::create_directories(folder);
  s.folder = folder.string();
  settlePrevious(folder, s.notes);
  writeFileAtomically((folder / "array.sbatch").string(), slurmArrayScript(spec, options, s.tasks));
  writeFileAtomically((folder / "merge.sbatch").string(), slurmMergeScript(spec, options));
  s.array_job = submit({"sbatch", "--parsable", "array.sbatch"}, folder, "array of shards");
  try {
    s.merge_job = submit({"sbatch", "--parsable", "--dependency=afterok:" + s.array_job, "merge.sbatch"}, folder, "merge job");
  } catch (const SlurmError& e) {  // nothing runs that nothing would merge
    runProgram({"scancel", s.array_job}, folder, folder / "scancel.out");
    throw SlurmError(std::string(e.what()) + " (array job " + s.array_job + " cancelled)");
  }
  writeFileAtomically((folder / "jobs").string(), "file " + absolute(spec.file) + "\narray " + s.array_job + "\nmerge " + s.merge_job +
                                                     "\ntasks " + std::to_string(s.tasks) + "\nmax_runs " +
                                                     std::to_string(options.max_runs) + "\n");
  return s;
}

namespace {

/// Rows of a results.csv (its header aside); 0 when there is none. A last row cut short counts
/// as not recorded, as --resume would.
std::size_t rowsIn(const BatchSpec& spec, const fs::path& results) {
  std::error_code ec;
  if (!fs::is_regular_file(results, ec)) return 0;
  try {
    return readBatchResults(spec, results.string()).size();
  } catch (const BatchInputError&) {
    const TextFile f = readTextFile(results.string());
    const std::size_t lines = static_cast<std::size_t>(std::count(f.text.begin(), f.text.end(), '\n'));
    return lines > 0 ? lines - 1 : 0;
  }
}

}  // namespace

BatchProgress batchProgress(const std::string& output_dir) {
  const fs::path out = absolute(output_dir), jobs_file = out / "slurm" / "jobs";
  std::error_code ec;
  const auto jobs = fs::is_regular_file(jobs_file, ec) ? readJobs(jobs_file) : std::map<std::string, std::string>{};
  // The batch file: the one submitted (its relative paths resolve), else the copy in the folder.
  const std::string file = jobs.count("file") ? jobs.at("file") : (out / kBatchFileCopy).string();
  const std::string max_runs = valueOf(jobs, "max_runs");
  BatchLoad load = loadBatchFile(file, max_runs.empty() ? kDefaultMaxRuns : std::stoull(max_runs));
  if (!load.ok())
    throw BatchInputError(output_dir + ": not a batch's output folder, or its batch file does not load (" + file + ": " +
                          (load.errors.empty() ? "no such file" : load.errors.front().str()) + ")");
  BatchSpec& spec = *load.spec;
  spec.output = out.string();
  BatchProgress p;
  p.runs = expandBatch(spec).size();
  p.recorded = rowsIn(spec, out / "results.csv");
  std::size_t shards = 0, shards_done = 0;
  if (fs::is_directory(out / "shards", ec))
    for (const auto& e : fs::directory_iterator(out / "shards")) {
      const std::string name = e.path().filename().string();
      if (name.empty() || name.find_first_not_of("0123456789") != std::string::npos || name.size() > 6) continue;  // not a shard's
      if (jobs.count("tasks") && std::stoul(name) >= std::stoul(jobs.at("tasks"))) continue;  // of a submission with more tasks
      const std::size_t rows = rowsIn(spec, e.path() / "results.csv");
      p.in_shards += rows, ++shards;
      if (jobs.count("tasks")) {
        const std::size_t n = std::stoul(jobs.at("tasks")), i = std::stoul(name);
        shards_done += rows == p.runs / n + (i < p.runs % n ? 1 : 0);
      }
    }
  std::ostringstream t;
  t << out.string() << ": " << (p.complete() ? "complete" : "in progress") << ", " << p.recorded << " of " << p.runs
    << " runs in results.csv\n";
  if (shards) {
    t << "  shards: " << p.in_shards << " runs recorded in " << shards << " shard folders";
    if (jobs.count("tasks")) t << ", " << shards_done << " of " << jobs.at("tasks") << " shards whole";
    t << "\n";
  }
  if (!jobs.empty()) t << queueText(jobs, out / "slurm");
  p.text = t.str();
  return p;
}

}  // namespace rhecs
