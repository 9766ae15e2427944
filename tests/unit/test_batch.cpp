// rhecs batch: the batch file's checks, the combinations, and runs on the test stages.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "helpers.hpp"
#include "batch/batch.hpp"

namespace fs = std::filesystem;

namespace {

/// A fresh folder with `base.yaml` (a source and a sink that can be made to fail) and the batch
/// file `text`, which refers to it.
std::string writeBatch(const std::string& folder, const std::string& text) {
  const fs::path dir = fs::path(::testing::TempDir()) / folder;
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "base.yaml") << "stages:\n  src:  { type: test.source }\n  sink: { type: test.sink, in: { in: src.value } }\n"
                                      "run: { frames: 20 }\n";
  std::ofstream(dir / "batch.yaml") << text;
  return (dir / "batch.yaml").string();
}

const char* kBatch = R"(base: base.yaml
vary:
  - name: sink
    alternatives:
      fine: { stages.sink.params.throw_at: -1 }
      fails: { stages.sink.params.throw_at: 5 }
  - name: frames
    path: run.frames
    values: [10, 20]
repeat: { path: stages.sink.params.sleep_us, seeds: [0, 1] }
metrics: [sink.frames_seen, stats.frames, stats.sink.frames, nosuch.metric]
output: out
)";

rhecs::BatchSpec load(const std::string& path) {
  const rhecs::BatchLoad b = rhecs::loadBatchFile(path);
  EXPECT_TRUE(b.ok()) << (b.errors.empty() ? "" : b.errors[0].str());
  return b.ok() ? *b.spec : rhecs::BatchSpec{};
}

}  // namespace

TEST(Batch, EveryCombinationOfTheAxesAndSeedsWithItsOverrides) {
  const rhecs::BatchSpec spec = load(writeBatch("batch_expand", kBatch));
  const auto runs = rhecs::expandBatch(spec);
  ASSERT_EQ(runs.size(), 8u);  // 2 alternatives × 2 values × 2 seeds
  EXPECT_EQ(runs[0].labels, (std::vector<std::string>{"fine", "10"}));
  EXPECT_EQ(*runs[0].seed, 0);
  EXPECT_EQ(runs[0].overrides, (std::vector<std::string>{"stages.sink.params.throw_at=-1", "run.frames=10", "stages.sink.params.sleep_us=0"}));
  EXPECT_EQ(runs[7].labels, (std::vector<std::string>{"fails", "20"}));
  EXPECT_EQ(*runs[7].seed, 1);
  // A range sweep: from, to (inclusive), step.
  const rhecs::BatchSpec ranged = load(writeBatch("batch_range", "base: base.yaml\nvary:\n  - { name: f, path: run.frames, range: [5, 20, 5] }\n"
                                                                  "metrics: [stats.frames]\noutput: out\n"));
  ASSERT_EQ(ranged.axes.size(), 1u);
  EXPECT_EQ(ranged.axes[0].labels, (std::vector<std::string>{"5", "10", "15", "20"}));
}

TEST(Batch, ProblemsInTheBatchFileAreReportedWithTheirPlace) {
  const std::string path = writeBatch("batch_bad", R"(base: base.yaml
vary:
  - name: a
    values: [1, 2]
  - { name: b, path: run.frames, range: [5, 1, 1] }
repaet: 3
metrics: [frames]
output: out
)");
  const rhecs::BatchLoad b = rhecs::loadBatchFile(path);
  ASSERT_FALSE(b.ok());
  auto has = [&](int line, const std::string& fragment) {
    for (const auto& d : b.errors)
      if (d.loc.line == line && d.loc.file == path && d.message.find(fragment) != std::string::npos) return true;
    return false;
  };
  EXPECT_TRUE(has(3, "needs 'alternatives'"));
  EXPECT_TRUE(has(5, "'range' needs step > 0, to ≥ from"));
  EXPECT_TRUE(has(6, "unknown key 'repaet'"));
  EXPECT_TRUE(has(7, "a metric is STAGE.KEY"));
}

TEST(Batch, OverridesAreCheckedAgainstThePipelineBeforeAnythingRuns) {
  const rhecs::BatchSpec spec = load(writeBatch("batch_check", R"(base: base.yaml
vary:
  - name: sink
    alternatives:
      fine: { stages.sink.params.throw_at: -1 }
      typo: { stages.sink.params.thorw_at: 5 }
metrics: [stats.frames]
output: out
)"));
  const auto problems = rhecs::checkBatch(spec, rhecs::test::testRegistry());
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].loc.line, 3);  // the axis
  EXPECT_NE(problems[0].message.find("choice 'typo'"), std::string::npos) << problems[0].message;
  EXPECT_NE(problems[0].message.find("thorw_at"), std::string::npos) << problems[0].message;
}

TEST(Batch, RunsEveryCombinationRecordsFailuresAndResumes) {
  const rhecs::BatchSpec spec = load(writeBatch("batch_run", kBatch));
  ASSERT_TRUE(rhecs::checkBatch(spec, rhecs::test::testRegistry()).empty());
  rhecs::BatchOptions options;
  options.jobs = 2;
  const auto results = rhecs::runBatch(spec, rhecs::test::testRegistry(), options);
  ASSERT_EQ(results.size(), 8u);
  for (const auto& r : results) {
    const bool fails = r.run.labels[0] == "fails";
    EXPECT_EQ(r.status, fails ? "failed" : "ok") << r.run.key();
    if (fails) {
      EXPECT_NE(r.error.find("boom at frame 5"), std::string::npos) << r.error;
      continue;
    }
    const double frames = std::stod(r.run.labels[1]);
    EXPECT_EQ(r.metrics[0], frames);  // sink.frames_seen
    EXPECT_EQ(r.metrics[1], frames);  // stats.frames
    EXPECT_EQ(r.metrics[2], frames);  // stats.sink.frames
    EXPECT_TRUE(std::isnan(r.metrics[3]));  // a metric no stage reports
  }
  // results.csv: the header and a row per run; summary.csv: a row per variant.
  auto lines = [](const fs::path& p) {
    std::ifstream in(p);
    std::vector<std::string> v;
    for (std::string l; std::getline(in, l);) v.push_back(l);
    return v;
  };
  const fs::path out = spec.output;
  auto rows = lines(out / "results.csv");
  ASSERT_EQ(rows.size(), 9u);
  EXPECT_EQ(rows[0], "run,sink,frames,seed,sink.frames_seen,stats.frames,stats.sink.frames,nosuch.metric,status,error,wall_s");
  EXPECT_EQ(lines(out / "summary.csv").size(), 5u);  // header + 4 variants
  const std::string table = rhecs::batchSummaryTable(spec, results);
  // A row per variant: its labels, ok/runs, then the metrics.
  EXPECT_EQ(std::count(table.begin(), table.end(), '\n'), 5) << table;
  EXPECT_NE(table.find("2/2"), std::string::npos) << table;
  EXPECT_NE(table.find("0/2"), std::string::npos) << table;  // the failing variant

  // --resume: drop the last three rows (as if the batch had been stopped); only those run again.
  std::ofstream(out / "results.csv") << rows[0] + "\n" + rows[1] + "\n" + rows[2] + "\n" + rows[3] + "\n" + rows[4] + "\n" + rows[5] + "\n";
  std::size_t ran = 0;
  options.resume = true;
  options.progress = [&](const rhecs::BatchResult&, std::size_t, std::size_t) { ++ran; };
  const auto resumed = rhecs::runBatch(spec, rhecs::test::testRegistry(), options);
  EXPECT_EQ(ran, 3u);
  ASSERT_EQ(resumed.size(), 8u);
  for (std::size_t i = 0; i < 8; ++i) {
    EXPECT_EQ(resumed[i].run.key(), results[i].run.key());
    EXPECT_EQ(resumed[i].status, results[i].status);
  }
  EXPECT_EQ(lines(out / "results.csv").size(), 9u);

  // --shard 1/2: the odd combinations only.
  options.resume = false, options.shard_index = 1, options.shard_count = 2, ran = 0;
  const auto shard = rhecs::runBatch(spec, rhecs::test::testRegistry(), options);
  ASSERT_EQ(shard.size(), 4u);
  for (const auto& r : shard) EXPECT_EQ(r.run.index % 2, 1u);
}

TEST(Batch, ShardsMergedGiveTheTableOfOneFullRun) {
  rhecs::BatchSpec spec = load(writeBatch("batch_merge", kBatch));
  rhecs::BatchOptions options;
  const auto full = rhecs::runBatch(spec, rhecs::test::testRegistry(), options);
  const std::string full_table = rhecs::batchSummaryTable(spec, full);
  std::vector<std::string> parts;
  for (int i = 0; i < 2; ++i) {
    rhecs::BatchSpec shard = spec;
    shard.output = spec.output + "_shard" + std::to_string(i);
    options.shard_index = i, options.shard_count = 2;
    rhecs::runBatch(shard, rhecs::test::testRegistry(), options);
    parts.push_back(shard.output + "/results.csv");
  }
  spec.output += "_merged";
  const auto merged = rhecs::mergeBatchResults(spec, parts);
  ASSERT_EQ(merged.size(), full.size());
  for (std::size_t i = 0; i < full.size(); ++i) {
    EXPECT_EQ(merged[i].run.key(), full[i].run.key());
    EXPECT_EQ(merged[i].status, full[i].status);
    for (std::size_t m = 0; m < full[i].metrics.size(); ++m) {
      if (!std::isnan(full[i].metrics[m])) {
        EXPECT_EQ(merged[i].metrics[m], full[i].metrics[m]);
      }
    }
  }
  EXPECT_EQ(rhecs::batchSummaryTable(spec, merged), full_table);
  // Another batch's results are refused.
  rhecs::BatchSpec other = load(writeBatch("batch_other", "base: base.yaml\nmetrics: [stats.frames]\noutput: out\n"));
  EXPECT_THROW(rhecs::mergeBatchResults(other, parts), std::runtime_error);
}
