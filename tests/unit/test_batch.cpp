// rhecs batch: the batch file's checks, the combinations, and runs on the test stages.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "helpers.hpp"
#include "batch/batch.hpp"
#include "rhecs/engine/engine.hpp"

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

namespace {

/// signal_filter.yaml with a second low-pass stage after the first: a different graph.
const char* kTwoFilters = R"(name: two_filters
stages:
  sine:    { type: signal.sine, params: { amplitude: 1.0, frequency_hz: 1.0 } }
  noisy:   { type: signal.noise, in: { in: sine.value }, params: { sigma: 0.2, seed: 7 } }
  smooth:  { type: signal.lowpass, in: { in: noisy.out }, params: { cutoff_hz: 4.0 } }
  smooth2: { type: signal.lowpass, in: { in: smooth.out }, params: { cutoff_hz: 4.0 } }
  check:   { type: signal.compare, in: { measured: smooth2.out, reference: sine.value } }
run: { frames: 600, max_in_flight: 4, clock: simulated, rate_hz: 60 }
)";

const std::string kSignalFilter = std::string(RHECS_SOURCE_DIR) + "/pipelines/signal_filter.yaml";

/// A folder with two_filters.yaml and the batch file `text`.
std::string writeTwoBases(const std::string& folder, const std::string& text) {
  const fs::path dir = fs::path(::testing::TempDir()) / folder;
  fs::remove_all(dir);
  fs::create_directories(dir / "batch");
  std::ofstream(dir / "two_filters.yaml") << kTwoFilters;
  std::ofstream(dir / "batch" / "b.yaml") << text;
  return (dir / "batch" / "b.yaml").string();
}

/// The metric of `file` run alone with these overrides, in an engine of its own.
double runAlone(const std::string& file, const std::vector<std::string>& overrides, const std::string& metric) {
  const rhecs::PipelineLoad l = rhecs::loadPipelineFile(file, rhecs::test::testRegistry(), overrides);
  EXPECT_TRUE(l.ok()) << rhecs::test::allErrors(l);
  if (!l.ok()) return NAN;
  rhecs::Engine engine(*l.pipeline, rhecs::EngineOptions{nullptr, rhecs::LogLevel::Off});
  return rhecs::metricOf(engine.run(), metric);
}

std::vector<std::string> linesOf(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> v;
  for (std::string l; std::getline(in, l);) v.push_back(l);
  return v;
}

}  // namespace

TEST(Batch, AnAlternativeMayNameItsOwnBase) {
  const rhecs::BatchSpec spec = load(writeTwoBases("batch_bases", "vary:\n  - name: graph\n    alternatives:\n"
                                                                  "      one: { base: " + kSignalFilter + " }\n"
                                                                  "      two: { base: ../two_filters.yaml, stages.smooth2.params.cutoff_hz: 6 }\n"
                                                                  "  - { name: cutoff, path: stages.smooth.params.cutoff_hz, values: [3, 5] }\n"
                                                                  "repeat: { path: stages.noisy.params.seed, seeds: [1, 2] }\n"
                                                                  "metrics: [check.rms_error]\noutput: out\n"));
  ASSERT_EQ(spec.axes.size(), 2u);
  const fs::path two = fs::path(spec.file).parent_path().parent_path() / "two_filters.yaml";  // relative to the batch file
  EXPECT_EQ(spec.axes[0].bases, (std::vector<std::string>{kSignalFilter, two.lexically_normal().string()}));
  const auto runs = rhecs::expandBatch(spec);
  ASSERT_EQ(runs.size(), 8u);
  EXPECT_EQ(runs[0].base, kSignalFilter);
  EXPECT_EQ(runs[7].base, two.lexically_normal().string());
  EXPECT_EQ(runs[7].overrides, (std::vector<std::string>{"stages.smooth2.params.cutoff_hz=6", "stages.smooth.params.cutoff_hz=5",
                                                         "stages.noisy.params.seed=2"}));
  ASSERT_TRUE(rhecs::checkBatch(spec, rhecs::test::testRegistry()).empty());
  rhecs::BatchOptions options;
  options.jobs = 2;
  const auto results = rhecs::runBatch(spec, rhecs::test::testRegistry(), options);
  ASSERT_EQ(results.size(), 8u);
  // Each row is its own file run alone with the row's overrides; the two graphs give different errors.
  for (const auto& r : results) {
    ASSERT_EQ(r.status, "ok") << r.run.key() << ": " << r.error;
    EXPECT_EQ(r.metrics[0], runAlone(r.run.base, r.run.overrides, "check.rms_error")) << r.run.key();
  }
  EXPECT_NE(results[0].metrics[0], results[4].metrics[0]);  // one and two, same cutoff and seed
  EXPECT_EQ(results[0].metrics[0], runAlone(kSignalFilter, {"stages.smooth.params.cutoff_hz=3", "stages.noisy.params.seed=1"},
                                            "check.rms_error"));
}

TEST(Batch, EachBaseAndEachChoiceIsCheckedAgainstTheBasesItRuns) {
  const std::string alternatives = "vary:\n  - name: graph\n    alternatives:\n"
                                   "      one: { base: " + kSignalFilter + " }\n"
                                   "      two: { base: ../two_filters.yaml }\n";
  // smooth2 exists in one of the two bases only: the problem is at the axis, naming the other base.
  rhecs::BatchSpec spec = load(writeTwoBases("batch_bases_check", alternatives +
                                             "  - { name: c2, path: stages.smooth2.params.cutoff_hz, values: [3] }\n"
                                             "metrics: [check.rms_error]\noutput: out\n"));
  auto problems = rhecs::checkBatch(spec, rhecs::test::testRegistry());
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].loc.line, 6);
  EXPECT_NE(problems[0].message.find("axis 'c2', choice '3' with " + kSignalFilter + ": "), std::string::npos) << problems[0].message;
  EXPECT_NE(problems[0].message.find("smooth2"), std::string::npos) << problems[0].message;
  // An alternative's base that does not load: at its axis, once.
  spec = load(writeTwoBases("batch_bases_missing", "vary:\n  - name: graph\n    alternatives:\n"
                                                   "      one: { base: " + kSignalFilter + " }\n"
                                                   "      gone: { base: ../nothing.yaml }\n"
                                                   "metrics: [check.rms_error]\noutput: out\n"));
  problems = rhecs::checkBatch(spec, rhecs::test::testRegistry());
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].loc.line, 2);
  EXPECT_NE(problems[0].message.find("axis 'graph', choice 'gone': "), std::string::npos) << problems[0].message;
  EXPECT_NE(problems[0].message.find("nothing.yaml"), std::string::npos) << problems[0].message;
  // No top-level base while an alternative names none; two axes that name bases.
  const rhecs::BatchLoad bad = rhecs::loadBatchFile(writeTwoBases("batch_bases_bad", alternatives +
                                                                  "      three: { stages.smooth.params.cutoff_hz: 2 }\n"
                                                                  "  - name: again\n    alternatives:\n"
                                                                  "      x: { base: ../two_filters.yaml }\n"
                                                                  "metrics: [check.rms_error]\noutput: out\n"));
  ASSERT_EQ(bad.errors.size(), 2u);
  EXPECT_EQ(bad.errors[0].loc.line, 7);
  EXPECT_NE(bad.errors[0].message.find("only one axis may name a base per alternative (axis 'graph' does)"), std::string::npos);
  EXPECT_EQ(bad.errors[1].loc.line, 1);
  EXPECT_NE(bad.errors[1].message.find("missing 'base'"), std::string::npos) << bad.errors[1].message;
}

TEST(Batch, ATaskThatFailsIsRecordedAsFailedWithItsReasonAndCountsInTheSummary) {
  const std::string path = writeBatch("batch_task", R"(base: base.yaml
vary:
  - { name: fail_at, path: stages.task.params.fail_at, values: [-1, 4] }
metrics: [stats.frames]
output: out
)");
  std::ofstream(fs::path(path).parent_path() / "base.yaml") << "stages:\n  src:  { type: test.source }\n"
                                                              "  task: { type: test.task, in: { in: src.value } }\nrun: { frames: 20 }\n";
  const rhecs::BatchSpec spec = load(path);
  const auto results = rhecs::runBatch(spec, rhecs::test::testRegistry(), {});
  ASSERT_EQ(results.size(), 2u);
  EXPECT_EQ(results[0].status, "ok");
  EXPECT_EQ(results[0].metrics[0], 20);
  EXPECT_EQ(results[1].status, "task failed");
  EXPECT_EQ(results[1].error, "stage 'task' (test.task), frame 4: the target was lost at frame 4");
  EXPECT_EQ(results[1].metrics[0], 5);  // frames 0..4 entered the graph, no new one after the failure
  const auto rows = linesOf(fs::path(spec.output) / "results.csv");
  ASSERT_EQ(rows.size(), 3u);
  // run, fail_at, seed (none), stats.frames, status, error (quoted: it has a comma), wall_s
  EXPECT_EQ(rows[2].substr(0, rows[2].rfind(',')),
            "1,4,,5,task failed,\"stage 'task' (test.task), frame 4: the target was lost at frame 4\"");
  // The failed task's run is a measurement: its frames are in its variant's summary (n = 1, ok = 0).
  const auto summary = linesOf(fs::path(spec.output) / "summary.csv");
  ASSERT_EQ(summary.size(), 3u);
  EXPECT_EQ(summary[2], "1,4,1,0,5,5,5,");  // variant, fail_at, runs, ok, median, p90, mean, std (one value: none)
}

TEST(Batch, EachRunLogsIntoItsOwnFileAtTheLevelAsked) {
  const std::string path = writeBatch("batch_logs", R"(base: base.yaml
vary:
  - { name: tag, path: stages.logger.params.tag, values: [red, green, blue] }
metrics: [stats.frames]
output: out
)");
  std::ofstream(fs::path(path).parent_path() / "base.yaml")
      << "stages:\n  src:    { type: test.source }\n  logger: { type: test.logger, in: { in: src.value }, params: { every: 5 } }\n"
         "  sink:   { type: test.sink, in: { in: logger.out } }\nrun: { frames: 20 }\n";
  rhecs::BatchSpec spec = load(path);
  rhecs::BatchOptions options;
  options.jobs = 3;
  ASSERT_EQ(rhecs::runBatch(spec, rhecs::test::testRegistry(), options).size(), 3u);
  const char* tags[] = {"red", "green", "blue"};
  for (std::size_t i = 0; i < 3; ++i) {
    const fs::path log = fs::path(spec.output) / "logs" / ("run-000" + std::to_string(i) + ".log");
    EXPECT_EQ(rhecs::batchLogPath(spec, rhecs::expandBatch(spec)[i]), log.string());
    std::vector<std::string> expected;  // frames 0, 5, 10, 15: this run's tag only, in frame order
    for (int frame = 0; frame < 20; frame += 5)
      for (const char* level : {"info  ", "warn  "})
        expected.push_back(std::string(level) + "logger frame " + std::to_string(frame) + ": " + (level[0] == 'i' ? "info" : "warn") +
                           " line, tag " + tags[i]);
    EXPECT_EQ(linesOf(log), expected) << log;
  }
  // Warnings and errors only: the same runs' warn lines.
  options.log_level = rhecs::LogLevel::Warn;
  spec.output += "_warn";
  rhecs::runBatch(spec, rhecs::test::testRegistry(), options);
  const auto warned = linesOf(fs::path(spec.output) / "logs" / "run-0002.log");
  ASSERT_EQ(warned.size(), 4u);
  for (const std::string& l : warned) EXPECT_EQ(l.rfind("warn  logger frame ", 0), 0u) << l;
}

TEST(Batch, JobsRunsAtATimeEvenBeyondTheCores) {
  // Three runs that each sleep 20 × 15 ms: in turn 0.9 s, all at once 0.3 s. Sleeping, not
  // computing, so the cores do not limit it: --jobs 3 on two cores runs the three at once.
  const rhecs::BatchSpec spec = load(writeBatch("batch_jobs", R"(base: base.yaml
vary:
  - { name: sleep, path: stages.sink.params.sleep_us, values: [15000, 15001, 15002] }
metrics: [stats.frames]
output: out
)"));
  rhecs::BatchOptions options;
  options.jobs = 3;
  const rhecs::Registry& registry = rhecs::test::testRegistry();  // loaded before the clock starts
  const auto t0 = std::chrono::steady_clock::now();
  const auto results = rhecs::runBatch(spec, registry, options);
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(results.size(), 3u);
  for (const auto& r : results) EXPECT_EQ(r.status, "ok") << r.error;
  EXPECT_GE(wall_s, 0.3);
  EXPECT_LT(wall_s, 0.6) << "the runs did not overlap";
}

TEST(Batch, RealtimeRunsEndWithOneJob) {
  // The engine's realtime source waits for room in its graph inside the graph's input node: with
  // only the run's own thread in the arena, the frame it waits for would never be processed.
  const std::string path = writeBatch("batch_realtime", R"(base: base.yaml
vary:
  - { name: frames, path: run.frames, values: [5, 6] }
metrics: [stats.frames]
output: out
)");
  std::ofstream(fs::path(path).parent_path() / "base.yaml")
      << "stages:\n  src:  { type: test.source }\n  sink: { type: test.sink, in: { in: src.value }, params: { sleep_us: 2000 } }\n"
         "run: { frames: 5, clock: realtime, rate_hz: 200 }\n";
  rhecs::BatchOptions options;
  options.jobs = 1;
  const auto results = rhecs::runBatch(load(path), rhecs::test::testRegistry(), options);  // ctest's timeout if it hangs
  ASSERT_EQ(results.size(), 2u);
  EXPECT_EQ(results[0].metrics[0], 5);
  EXPECT_EQ(results[1].metrics[0], 6);
}
