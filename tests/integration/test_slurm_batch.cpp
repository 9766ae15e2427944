// `rhecs batch FILE --slurm` and `rhecs batch status DIR` (issue 18) against a real Slurm: the
// test starts Debian's munged, slurmctld and slurmd for this machine alone (no cgroups:
// proctrack/linuxproc, task/none; its own ports, state and munge socket in a scratch folder),
// submits the batch and waits for its merge job.
#include <gtest/gtest.h>
#include <pwd.h>

#include <cmath>
#include <fstream>
#include <random>
#include <regex>

#include "batch/batch.hpp"
#include "scratch.hpp"

namespace fs = std::filesystem;
using rhecs::test::runTool;
using rhecs::test::freePort;
using rhecs::test::slurp;

namespace {

int sh(const std::string& command) {
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/// A one-node Slurm of this machine for the test program's life (ctest runs each test in a
/// program of its own: a Slurm each); SLURM_CONF names it, so
/// that sbatch and squeue (and the rhecs the test runs) use it.
class LocalSlurm : public ::testing::Environment {
 public:
  void SetUp() override {
    dir_ = rhecs::test::scratchDir("slurm");
    for (const char* d : {"state", "spool", "log"}) fs::create_directories(dir_ / d);
    {
      std::ofstream key(dir_ / "munge.key", std::ios::binary);
      std::random_device rd;
      for (int i = 0; i < 1024; ++i) key.put(static_cast<char>(rd()));
    }
    fs::permissions(dir_ / "munge.key", fs::perms::owner_read | fs::perms::owner_write);
    const std::string d = dir_.string();
    ASSERT_EQ(sh("munged --force --socket=" + d + "/munge.sock --key-file=" + d + "/munge.key --pid-file=" + d +
                 "/munged.pid --log-file=" + d + "/log/munged.log --seed-file=" + d + "/munge.seed"),
              0)
        << "munged (Debian's munge) did not start: " << slurp(dir_ / "log/munged.log");
    char host[256] = "";
    ::gethostname(host, sizeof host - 1);
    const std::string node = std::string(host).substr(0, std::string(host).find('.'));
    const std::string user = ::getpwuid(::geteuid())->pw_name;
    const int ctld_port = freePort();
    int slurmd_port = freePort();
    while (slurmd_port == ctld_port) slurmd_port = freePort();
    std::ofstream(dir_ / "slurm.conf") << "ClusterName=rhecs-test\nSlurmctldHost=" << node << "(127.0.0.1)\n"
                                       << "SlurmctldPort=" << ctld_port << "\nSlurmdPort=" << slurmd_port << "\n"
                                       << "SlurmUser=" << user << "\nSlurmdUser=" << user << "\n"
                                       << "AuthType=auth/munge\nCredType=cred/munge\nAuthInfo=socket=" << d << "/munge.sock\n"
                                       << "StateSaveLocation=" << d << "/state\nSlurmdSpoolDir=" << d << "/spool\n"
                                       << "SlurmctldPidFile=" << d << "/slurmctld.pid\nSlurmdPidFile=" << d << "/slurmd.pid\n"
                                       << "SlurmctldLogFile=" << d << "/log/slurmctld.log\nSlurmdLogFile=" << d << "/log/slurmd.log\n"
                                       << "ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nJobAcctGatherType=jobacct_gather/none\n"
                                       << "AccountingStorageType=accounting_storage/none\nSelectType=select/cons_tres\n"
                                       << "SelectTypeParameters=CR_Core\nMpiDefault=none\nReturnToService=2\nSchedulerType=sched/backfill\n"
                                       << "NodeName=" << node << " NodeAddr=127.0.0.1 CPUs=" << std::thread::hardware_concurrency()
                                       << " State=UNKNOWN\nPartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n";
    ::setenv("SLURM_CONF", (dir_ / "slurm.conf").c_str(), 1);
    ASSERT_EQ(sh("slurmctld -f " + d + "/slurm.conf"), 0) << slurp(dir_ / "log/slurmctld.log");
    ASSERT_EQ(sh("slurmd -f " + d + "/slurm.conf"), 0) << slurp(dir_ / "log/slurmd.log");
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (sh("sinfo -h -o %T 2>/dev/null | grep -q idle") != 0) {
      ASSERT_LT(std::chrono::steady_clock::now(), until) << "the node never became idle:\n"
                                                          << slurp(dir_ / "log/slurmctld.log") << slurp(dir_ / "log/slurmd.log");
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  }
  void TearDown() override {
    sh("scancel --quiet --user=$(id -un) 2>/dev/null");
    for (const char* pid : {"slurmd.pid", "slurmctld.pid", "munged.pid"}) {
      const std::string text = slurp(dir_ / pid);
      if (!text.empty()) ::kill(std::stoi(text), SIGTERM);
    }
  }
  static fs::path dir() { return rhecs::test::scratchDir("slurm"); }

 private:
  fs::path dir_;
};

const ::testing::Environment* const kSlurm = ::testing::AddGlobalTestEnvironment(new LocalSlurm);
const std::string kPlugins = "--plugin-path=" RHECS_TEST_PLUGIN_DIR;

std::string writeBatch(const std::string& name, const std::string& sleep_us = "[0, 1000]") {
  const fs::path dir = LocalSlurm::dir();
  std::ofstream(dir / "base.yaml") << "stages:\n  src:  { type: test.source }\n  sink: { type: test.sink, in: { in: src.value } }\n"
                                      "run: { frames: 10 }\n";
  std::ofstream(dir / (name + ".yaml")) << "base: base.yaml\nvary:\n  - name: sink\n    alternatives:\n"
                                           "      fine: { stages.sink.params.throw_at: -1 }\n      fails: { stages.sink.params.throw_at: 5 }\n"
                                           "  - { name: frames, path: run.frames, values: [10, 20, 30] }\n"
                                           "repeat: { path: stages.sink.params.sleep_us, seeds: " << sleep_us << " }\n"
                                           "metrics: [sink.frames_seen, stats.frames]\noutput: "
                                        << name << "_out\n";
  return (dir / (name + ".yaml")).string();
}

/// `rhecs batch status DIR` until it says "complete", or its last word after `timeout`.
std::string statusUntilComplete(const std::string& out, std::chrono::seconds timeout, const std::string& wanted = ": complete") {
  const auto until = std::chrono::steady_clock::now() + timeout;
  std::string said;
  while (std::chrono::steady_clock::now() < until) {
    const auto s = runTool(LocalSlurm::dir(), {"batch", "status", out});
    EXPECT_EQ(s.exit_code, 0) << s.err;
    said = s.out;
    if (said.find(wanted) != std::string::npos) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  return said;
}

std::vector<rhecs::BatchResult> results(const std::string& file, const std::string& csv) {
  const rhecs::BatchLoad b = rhecs::loadBatchFile(file);
  return b.ok() ? rhecs::readBatchResults(*b.spec, csv) : std::vector<rhecs::BatchResult>{};
}

void expectSameTable(const std::vector<rhecs::BatchResult>& a, const std::vector<rhecs::BatchResult>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].run.key(), b[i].run.key());
    EXPECT_EQ(a[i].status, b[i].status);
    for (std::size_t m = 0; m < a[i].metrics.size(); ++m) EXPECT_TRUE(a[i].metrics[m] == b[i].metrics[m] || std::isnan(b[i].metrics[m]));
  }
}

}  // namespace

TEST(SlurmBatch, AnArrayOfShardsAndItsMergeGiveTheTableOfOneProcess) {
  const std::string file = writeBatch("array"), out = (LocalSlurm::dir() / "array_out").string();
  const auto submitted = runTool(LocalSlurm::dir(), {kPlugins, "batch", file, "--slurm", "--partition", "test", "--time", "5",
                                                     "--array-max", "2", "--tasks", "4"});
  ASSERT_EQ(submitted.exit_code, 0) << submitted.err;
  std::smatch ids;
  ASSERT_TRUE(std::regex_search(submitted.out, ids, std::regex(R"(array job (\d+) \(4 tasks, 2 at once\), merge job (\d+) after it)")))
      << submitted.out;
  // The merge waits on the array: Slurm holds it for its dependency.
  EXPECT_NE(slurp(out + "/slurm/jobs").find("merge " + ids[2].str()), std::string::npos);
  const std::string said = statusUntilComplete(out, std::chrono::seconds(150));
  ASSERT_NE(said.find(": complete, 12 of 12 runs in results.csv"), std::string::npos) << said << slurp(out + "/slurm/merge.out");
  EXPECT_NE(said.find("12 runs recorded in 4 shard folders, 4 of 4 shards whole"), std::string::npos) << said;
  EXPECT_NE(said.find("array job " + ids[1].str() + " (4 tasks)"), std::string::npos) << said;
  // Shard I holds the runs I, I + 4, I + 8.
  for (int i = 0; i < 4; ++i)
    for (const auto& r : results(file, out + "/shards/" + std::to_string(i) + "/results.csv")) EXPECT_EQ(r.run.index % 4, std::size_t(i));

  const auto one = runTool(LocalSlurm::dir(), {kPlugins, "batch", file, "--output", out + "_one"});
  ASSERT_EQ(one.exit_code, 0) << one.err;
  expectSameTable(results(file, out + "/results.csv"), results(file, out + "_one/results.csv"));
  EXPECT_EQ(slurp(out + "/summary.csv"), slurp(out + "_one/summary.csv"));
}

TEST(SlurmBatch, ATaskThatFailsHoldsTheMergeAndSubmittingAgainFinishes) {
  const std::string file = writeBatch("again"), out = (LocalSlurm::dir() / "again_out").string();
  // Shard 1's folder is a file: its task ends with exit 2, and the merge's dependency can never be met.
  fs::create_directories(out + "/shards");
  std::ofstream(out + "/shards/1") << "in the way\n";
  const std::vector<std::string> submit = {kPlugins, "batch", file, "--slurm", "--time", "5", "--tasks", "3"};
  ASSERT_EQ(runTool(LocalSlurm::dir(), submit).exit_code, 0);
  const std::string held = statusUntilComplete(out, std::chrono::seconds(120), "DependencyNeverSatisfied");
  ASSERT_NE(held.find("PENDING (DependencyNeverSatisfied)"), std::string::npos) << held;
  EXPECT_NE(held.find("submit the batch again with --slurm"), std::string::npos) << held;
  EXPECT_NE(held.find("in progress, 0 of 12 runs"), std::string::npos) << held;
  EXPECT_NE(slurp(out + "/slurm/task-1.out").find("not a folder"), std::string::npos) << slurp(out + "/slurm/task-1.out");
  const std::string shard0 = slurp(out + "/shards/0/results.csv");

  fs::remove(out + "/shards/1");
  // Submitted again: the held merge of the first submission is cancelled, a new pair queued.
  const auto again = runTool(LocalSlurm::dir(), submit);
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_NE(again.err.find("merge job"), std::string::npos) << again.err;
  EXPECT_NE(again.err.find("(PENDING (DependencyNeverSatisfied)) was cancelled"), std::string::npos) << again.err;
  const std::string said = statusUntilComplete(out, std::chrono::seconds(150));
  ASSERT_NE(said.find(": complete, 12 of 12 runs"), std::string::npos) << said;
  // The shards that had finished ran nothing again: their results.csv is as it was.
  EXPECT_EQ(slurp(out + "/shards/0/results.csv"), shard0);
}

TEST(SlurmBatch, WithoutSbatchTheBatchIsNotSubmittedAndSaysWhy) {
  const std::string file = writeBatch("nosbatch");
  const char* given = std::getenv("PATH");
  const std::string path = given ? given : "/usr/bin:/bin";
  ::setenv("PATH", "/nonexistent", 1);
  const auto r = runTool(LocalSlurm::dir(), {kPlugins, "batch", file, "--slurm"});
  ::setenv("PATH", path.c_str(), 1);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("the batch was not submitted: sbatch did not take the array of shards (Slurm's sbatch is needed"), std::string::npos)
      << r.err;
}

TEST(SlurmBatch, StatusOfAFolderThatIsNoBatchsIsRefused) {
  const auto r = runTool(LocalSlurm::dir(), {"batch", "status", (LocalSlurm::dir() / "state").string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("not a batch's output folder"), std::string::npos) << r.err;
}

TEST(SlurmBatch, ABatchWhoseArrayIsStillQueuedIsNotSubmittedAgainAndAPathSbatchCannotHoldIsRefused) {
  const std::string file = writeBatch("twice", "[100000, 200000]"), out = (LocalSlurm::dir() / "twice_out").string();
  // Slow tasks (a second a frame), one at a time: the array is still queued when it comes again.
  const std::vector<std::string> slow = {kPlugins, "batch", file, "--slurm", "--tasks", "3", "--array-max", "1"};
  ASSERT_EQ(runTool(LocalSlurm::dir(), slow).exit_code, 0);
  const auto again = runTool(LocalSlurm::dir(), slow);
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_TRUE(std::regex_search(again.err, std::regex(R"(this batch's array job \d+ still has \d+ tasks in the queue: wait for it, or scancel \d+)")))
      << again.err;
  sh("scancel --quiet --user=$(id -un)");
  const auto spaced = runTool(LocalSlurm::dir(), {kPlugins, "batch", file, "--slurm", "--output", out + " two"});
  EXPECT_EQ(spaced.exit_code, 1);
  EXPECT_NE(spaced.err.find("has a space, a quote or a % in its path"), std::string::npos) << spaced.err;
  const auto partition = runTool(LocalSlurm::dir(), {kPlugins, "batch", file, "--slurm", "--partition", "a b"});
  EXPECT_EQ(partition.exit_code, 1);
  EXPECT_NE(partition.err.find("is not a partition's name"), std::string::npos) << partition.err;
}
