// `mpirun -n N rhecs batch FILE --mpi` (issue 18): Debian's OpenMPI runs the batch's runs on
// ranks that ask for the next as they finish, rank 0 writing the one results.csv; the table is
// that of a one-process run; a rank that dies ends the job naming its run, and --resume finishes.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/types.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <regex>

#include "batch/batch.hpp"
#include "scratch.hpp"

namespace fs = std::filesystem;
using rhecs::test::runTool;
using rhecs::test::slurp;
using rhecs::test::ToolProcess;

namespace {

const fs::path& dir() {
  static const fs::path d = rhecs::test::scratchDir("mpi_batch");
  return d;
}
const std::string kPlugins = "--plugin-path=" RHECS_TEST_PLUGIN_DIR;

/// mpirun with `ranks` ranks on this machine (more than its cores; as root, allowed).
std::vector<std::string> mpirun(int ranks) {
  std::vector<std::string> v = {"mpirun", "-n", std::to_string(ranks), "--oversubscribe"};
  if (::geteuid() == 0) v.push_back("--allow-run-as-root");
  return v;
}

/// A batch of the test stages in `name`.yaml, `alternatives` its one axis.
std::string writeBatch(const std::string& name, const std::string& alternatives) {
  std::ofstream(dir() / "base.yaml") << "stages:\n  src:  { type: test.source }\n  sink: { type: test.sink, in: { in: src.value } }\n"
                                        "run: { frames: 10 }\n";
  const fs::path file = dir() / (name + ".yaml");
  std::ofstream(file) << "base: base.yaml\nvary:\n  - name: variant\n    alternatives:\n" << alternatives
                      << "metrics: [sink.frames_seen, stats.frames, stats.sink.frames]\noutput: " << name << "_out\n";
  return file.string();
}

rhecs::BatchSpec load(const std::string& file) {
  const rhecs::BatchLoad b = rhecs::loadBatchFile(file);
  EXPECT_TRUE(b.ok()) << (b.errors.empty() ? "" : b.errors[0].str());
  return b.ok() ? *b.spec : rhecs::BatchSpec{};
}

/// The same runs, statuses and metrics (wall_s aside): what a run computes, wherever it ran.
void expectSameTable(const std::vector<rhecs::BatchResult>& a, const std::vector<rhecs::BatchResult>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].run.key(), b[i].run.key());
    EXPECT_EQ(a[i].status, b[i].status) << a[i].run.key();
    EXPECT_EQ(a[i].error, b[i].error) << a[i].run.key();
    for (std::size_t m = 0; m < a[i].metrics.size(); ++m)
      if (!std::isnan(a[i].metrics[m])) {
        EXPECT_EQ(a[i].metrics[m], b[i].metrics[m]) << a[i].run.key() << " metric " << m;
      }
  }
}

/// How many runs each rank's progress lines name ("(rank 2)").
std::map<int, int> runsPerRank(const std::string& err) {
  std::map<int, int> n;
  static const std::regex line(R"(\] .*\(rank (\d+)\): )");
  for (auto it = std::sregex_iterator(err.begin(), err.end(), line); it != std::sregex_iterator(); ++it) ++n[std::stoi((*it)[1])];
  return n;
}

/// The pid of rank `rank` among the children of `mpirun_pid` (OpenMPI sets OMPI_COMM_WORLD_RANK).
pid_t rankPid(pid_t mpirun_pid, int rank) {
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream stat(e.path() / "stat");
    std::string pid, comm, state;
    pid_t parent = 0;
    if (!(stat >> pid >> comm >> state >> parent) || parent != mpirun_pid) continue;
    std::string env = slurp(e.path() / "environ");
    std::replace(env.begin(), env.end(), '\0', '\n');
    if (("\n" + env).find("\nOMPI_COMM_WORLD_RANK=" + std::to_string(rank) + "\n") != std::string::npos) return std::stoi(name);
  }
  return -1;
}

}  // namespace

TEST(MpiBatch, RanksTakeRunsAsTheyFinishAndTheTableIsThatOfOneProcess) {
  // One slow run (6 s on its first frame) and seven quick ones: with runs handed out as ranks
  // finish, the rank that took the slow one runs it alone while the other runs all seven (a
  // split made beforehand would give each rank four).
  std::string alternatives = "      slow: { stages.sink.params.first_sleep_us: 6000000 }\n";
  for (int k = 1; k <= 7; ++k) alternatives += "      quick" + std::to_string(k) + ": { run.frames: " + std::to_string(10 + k) + " }\n";
  const std::string file = writeBatch("dynamic", alternatives);
  const rhecs::BatchSpec spec = load(file);

  ToolProcess mpi(dir(), {kPlugins, "batch", file, "--mpi", "--output", (dir() / "dynamic_mpi").string()}, "dynamic_mpi", mpirun(3));
  ASSERT_EQ(mpi.wait(std::chrono::seconds(90)), 0) << mpi.err();
  const std::map<int, int> per_rank = runsPerRank(mpi.err());
  ASSERT_EQ(per_rank.size(), 2u) << mpi.err();  // ranks 1 and 2 ran them; rank 0 hands out
  const bool slow_on_1 = mpi.err().find("slow (rank 1)") != std::string::npos;
  EXPECT_EQ(per_rank.at(slow_on_1 ? 1 : 2), 1) << mpi.err();
  EXPECT_EQ(per_rank.at(slow_on_1 ? 2 : 1), 7) << mpi.err();
  EXPECT_NE(mpi.out().find("8 runs, 0 failed"), std::string::npos) << mpi.out();

  const auto one = runTool(dir(), {kPlugins, "batch", file, "--output", (dir() / "dynamic_one").string()});
  ASSERT_EQ(one.exit_code, 0) << one.err;
  expectSameTable(rhecs::readBatchResults(spec, (dir() / "dynamic_mpi/results.csv").string()),
                  rhecs::readBatchResults(spec, (dir() / "dynamic_one/results.csv").string()));
  EXPECT_EQ(slurp(dir() / "dynamic_mpi/summary.csv"), slurp(dir() / "dynamic_one/summary.csv"));
}

TEST(MpiBatch, ARankThatDiesEndsTheJobNamingItsRunAndResumeFinishesTheSameTable) {
  // Six runs of a second each (0.1 s a frame), one of which fails its stage.
  std::string alternatives;
  for (int k = 1; k <= 5; ++k)
    alternatives += "      r" + std::to_string(k) + ": { stages.sink.params.sleep_us: 100000, run.frames: " + std::to_string(8 + k) + " }\n";
  alternatives += "      fails: { stages.sink.params.sleep_us: 100000, stages.sink.params.throw_at: 4 }\n";
  const std::string file = writeBatch("dies", alternatives);
  const rhecs::BatchSpec spec = load(file);
  const std::string out = (dir() / "dies_mpi").string(), results = out + "/results.csv";

  {
    ToolProcess mpi(dir(), {kPlugins, "batch", file, "--mpi", "--output", out}, "dies_mpi", mpirun(3));
    // Once a run is recorded, rank 1 is killed (SIGKILL: nothing of it runs after).
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    auto rows = [&] {
      const std::string text = slurp(results);
      return std::count(text.begin(), text.end(), '\n') - 1;  // the header's line aside
    };
    while (rows() < 1 && std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const pid_t rank1 = rankPid(mpi.pid(), 1);
    ASSERT_GT(rank1, 0) << "rank 1 not found among mpirun's children";
    ASSERT_EQ(::kill(rank1, SIGKILL), 0);
    const std::optional<int> code = mpi.wait(std::chrono::seconds(60));
    ASSERT_TRUE(code.has_value()) << "mpirun did not end after a rank died";
    EXPECT_NE(*code, 0);
    // mpirun names the rank; rank 0 names the runs in flight, rank 1's among them.
    EXPECT_NE(mpi.err().find("rank 1"), std::string::npos) << mpi.err();
    EXPECT_TRUE(std::regex_search(mpi.err(), std::regex(R"(waiting for those in flight \(.*run \d+ on rank 1)"))) << mpi.err();
  }
  // What was recorded is whole (every row parses), and less than the batch.
  const auto partial = rhecs::readBatchResults(spec, results);
  EXPECT_GE(partial.size(), 1u);
  EXPECT_LT(partial.size(), 6u);

  ToolProcess resumed(dir(), {kPlugins, "batch", file, "--mpi", "--resume", "--output", out}, "dies_resumed", mpirun(3));
  ASSERT_EQ(resumed.wait(std::chrono::seconds(90)), 0) << resumed.err();
  EXPECT_NE(resumed.err().find("[" + std::to_string(6 - partial.size()) + "/" + std::to_string(6 - partial.size()) + "]"),
            std::string::npos)
      << "only the runs not recorded run again:\n"
      << resumed.err();
  const auto one = runTool(dir(), {kPlugins, "batch", file, "--output", (dir() / "dies_one").string()});
  ASSERT_EQ(one.exit_code, 0) << one.err;
  expectSameTable(rhecs::readBatchResults(spec, results), rhecs::readBatchResults(spec, (dir() / "dies_one/results.csv").string()));
}

TEST(MpiBatch, WithoutMpirunItIsOneRankThatRunsTheBatchAndSaysSo) {
  const std::string file = writeBatch("single", "      a: { run.frames: 5 }\n      b: { stages.sink.params.throw_at: 2 }\n");
  const auto r = runTool(dir(), {kPlugins, "batch", file, "--mpi"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("--mpi with one rank"), std::string::npos) << r.err;
  const auto results = rhecs::readBatchResults(load(file), (dir() / "single_out/results.csv").string());
  ASSERT_EQ(results.size(), 2u);
  EXPECT_EQ(results[0].metrics[0], 5);
  EXPECT_EQ(results[1].status, "failed");
}

TEST(MpiBatch, MpiTakesNeitherJobsNorAShard) {
  const std::string file = writeBatch("refused", "      a: { run.frames: 5 }\n");
  for (const std::vector<std::string>& extra : {std::vector<std::string>{"--jobs", "2"}, {"--shard", "0/2"}}) {
    std::vector<std::string> args = {kPlugins, "batch", file, "--mpi"};
    args.insert(args.end(), extra.begin(), extra.end());
    const auto r = runTool(dir(), args);
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_TRUE(r.err.find("--mpi excludes " + extra[0]) != std::string::npos || r.err.find(extra[0] + " excludes --mpi") != std::string::npos)
        << r.err;
  }
}

TEST(MpiBatch, ARank0ThatCannotGoOnEndsTheJobRatherThanLeaveTheOthersWaiting) {
  const std::string file = writeBatch("foreign", "      a: { run.frames: 5 }\n      b: { run.frames: 6 }\n");
  const fs::path out = dir() / "foreign_mpi";
  fs::create_directories(out);
  std::ofstream(out / "results.csv") << "not,a,batch\n1,2,3\n";
  ToolProcess mpi(dir(), {kPlugins, "batch", file, "--mpi", "--resume", "--output", out.string()}, "foreign_mpi", mpirun(3));
  const std::optional<int> code = mpi.wait(std::chrono::seconds(60));
  ASSERT_TRUE(code.has_value()) << "the job hung:\n" << mpi.err();
  EXPECT_NE(*code, 0);
  EXPECT_NE(mpi.err().find("not a results.csv of this batch"), std::string::npos) << mpi.err();
  EXPECT_EQ(slurp(out / "results.csv"), "not,a,batch\n1,2,3\n");  // left as it was
}
