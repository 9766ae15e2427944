// rhecs batch: the batch file's checks, the combinations, and runs on the test stages.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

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
metrics: [sink.frames_seen, stats.frames, stats.sink.frames, sink.nosuch_key]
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
    EXPECT_TRUE(std::isnan(r.metrics[3]));  // a key the stage does not report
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
  EXPECT_EQ(rows[0], "run,sink,frames,seed,sink.frames_seen,stats.frames,stats.sink.frames,sink.nosuch_key,status,error,wall_s");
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

namespace {

/// The errors of loading the batch file `text` (base.yaml beside it), as "LINE:COL: message".
std::vector<std::string> batchErrors(const std::string& folder, const std::string& text, std::size_t max_runs = rhecs::kDefaultMaxRuns) {
  const std::string path = writeBatch(folder, text);
  const rhecs::BatchLoad b = rhecs::loadBatchFile(path, max_runs);
  std::vector<std::string> out;
  for (const auto& d : b.errors) {
    EXPECT_EQ(d.loc.file, path);
    out.push_back(std::to_string(d.loc.line) + ":" + std::to_string(d.loc.col) + ": " + d.message);
  }
  return out;
}

bool hasError(const std::vector<std::string>& errors, const std::string& place, const std::string& fragment) {
  for (const std::string& e : errors)
    if (e.rfind(place + ":", 0) == 0 && e.find(fragment) != std::string::npos) return true;
  return false;
}

std::string joined(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += x + "\n";
  return s;
}

std::string fileText(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace

TEST(Batch, ABatchOfTooManyRunsIsRefusedAtThePlaceThatMakesItLarge) {
  // 200000 seeds: more than the 100000 allowed, at the count (line 2, column 36).
  auto e = batchErrors("batch_big_repeat", "base: base.yaml\nrepeat: { path: run.frames, count: 200000 }\nmetrics: [stats.frames]\noutput: out\n");
  EXPECT_TRUE(hasError(e, "2:36", "more than 100000 runs")) << joined(e);
  EXPECT_TRUE(hasError(e, "2:36", "--max-runs")) << joined(e);
  EXPECT_TRUE(batchErrors("batch_big_repeat2", "base: base.yaml\nrepeat: { path: run.frames, count: 200000 }\nmetrics: [stats.frames]\noutput: out\n",
                          300000).empty());
  for (const std::string count : {"0", "-3", "1.5", "many"}) {
    e = batchErrors("batch_bad_count", "base: base.yaml\nrepeat: { path: run.frames, count: " + count + " }\nmetrics: [stats.frames]\noutput: out\n");
    EXPECT_TRUE(hasError(e, "2", "")) << count;
    EXPECT_NE(joined(e).find(">= 1"), std::string::npos) << count << ": " << joined(e);
  }
  // 40 axes of 4 values: 4^8 = 65536 runs fit, the 9th axis (line 11) makes 262144.
  std::string axes = "base: base.yaml\nvary:\n";
  for (int i = 0; i < 40; ++i) axes += "  - { name: a" + std::to_string(i) + ", path: run.frames, values: [1, 2, 3, 4] }\n";
  axes += "metrics: [stats.frames]\noutput: out\n";
  e = batchErrors("batch_big_axes", axes);
  ASSERT_EQ(e.size(), 1u) << joined(e);
  EXPECT_TRUE(hasError(e, "11:5", "axis 'a8'")) << joined(e);
  EXPECT_NE(e[0].find("65536 × 4"), std::string::npos) << e[0];
  // --max-runs 1000000: 4^9 fits, the 10th axis (line 12) makes 4^10 = 1048576.
  e = batchErrors("batch_big_axes2", axes, 1000000);
  EXPECT_TRUE(hasError(e, "12:5", "axis 'a9'")) << joined(e);
}

TEST(Batch, AxesMetricsAndDocumentsThatCannotBeMeantAreErrorsAtTheirPlace) {
  const auto e = batchErrors("batch_bad_axes", R"(base: base.yaml
vary:
  - { name: both, path: run.frames, values: [1, 2], range: [1, 4, 1] }
  - { name: nan, path: run.frames, range: [.nan, 4, 1] }
  - { name: inf, path: run.frames, range: [1, .inf, 1] }
  - { name: dup, path: run.frames, values: [1, 2, 1] }
  - name: alt
    alternatives:
      a: { run.frames: 1 }
      a: { run.frames: 2 }
metrics: [stats.frames, stats.bogus, stats.sink.bogus_us]
output: out
)");
  EXPECT_TRUE(hasError(e, "3:5", "both 'values' and 'range'")) << joined(e);
  EXPECT_TRUE(hasError(e, "4:43", "finite")) << joined(e);
  EXPECT_TRUE(hasError(e, "5:43", "finite")) << joined(e);
  EXPECT_TRUE(hasError(e, "6:51", "'1' twice")) << joined(e);
  EXPECT_TRUE(hasError(e, "10:7", "'a' twice")) << joined(e);
  EXPECT_TRUE(hasError(e, "11:25", "unknown metric 'stats.bogus'")) << joined(e);
  EXPECT_TRUE(hasError(e, "11:38", "unknown metric 'stats.sink.bogus_us'")) << joined(e);
  const auto docs = batchErrors("batch_two_docs", "base: base.yaml\nmetrics: [stats.frames]\noutput: out\n---\noutput: other\n");
  EXPECT_TRUE(hasError(docs, "5:1", "second one begins here")) << joined(docs);
  // Found by fuzz_batch: a ',' after the document once hung the loader (yaml-cpp 0.7's LoadAll).
  const auto comma = batchErrors("batch_stray_comma", "{ base: base.yaml, metrics: [stats.frames], output: out } ,\n");
  EXPECT_TRUE(hasError(comma, "1:59", "not valid YAML: no value can begin here")) << joined(comma);
  // A metric of a stage no base has: at the metric, before anything runs.
  const rhecs::BatchSpec spec = load(writeBatch("batch_bad_stage", "base: base.yaml\nmetrics: [sink.frames_seen, snk.frames_seen, stats.sinc.p99_us]\n"
                                                                 "output: out\n"));
  const auto problems = rhecs::checkBatch(spec, rhecs::test::testRegistry());
  ASSERT_EQ(problems.size(), 2u);
  EXPECT_EQ(problems[0].loc.line, 2);
  EXPECT_EQ(problems[0].loc.col, 29);
  EXPECT_NE(problems[0].message.find("no stage 'snk'"), std::string::npos) << problems[0].message;
  EXPECT_EQ(problems[1].loc.col, 46);
  EXPECT_NE(problems[1].message.find("no stage 'sinc'"), std::string::npos) << problems[1].message;
}

TEST(Batch, JobsAreCappedAtTheRunsToDoAndASaneThreadCount) {
  const int threads = std::max(2, 4 * static_cast<int>(std::thread::hardware_concurrency()));
  EXPECT_EQ(rhecs::batchJobs(100000, 4), 4);
  EXPECT_EQ(rhecs::batchJobs(100000, 1000000), threads);
  EXPECT_EQ(rhecs::batchJobs(3, 1000000), std::min(3, threads));
  EXPECT_EQ(rhecs::batchJobs(5, 0), 1);
  const rhecs::BatchSpec spec = load(writeBatch("batch_many_jobs", "base: base.yaml\nvary:\n  - { name: f, path: run.frames, values: [3, 4, 5] }\n"
                                                                  "metrics: [stats.frames]\noutput: out\n"));
  rhecs::BatchOptions options;
  options.jobs = 100000;
  std::vector<std::string> notices;
  options.notice = [&](const std::string& n) { notices.push_back(n); };
  const auto results = rhecs::runBatch(spec, rhecs::test::testRegistry(), options);
  ASSERT_EQ(results.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(results[i].metrics[0], 3.0 + static_cast<double>(i));
  ASSERT_EQ(notices.size(), 1u);
  EXPECT_NE(notices[0].find("--jobs 100000 capped to 3"), std::string::npos) << notices[0];
}

TEST(Batch, ResumeDropsALastRowCutShortAndRunsItAgain) {
  const rhecs::BatchSpec spec = load(writeBatch("batch_cut", "base: base.yaml\nvary:\n  - { name: f, path: run.frames, values: [3, 4, 5] }\n"
                                                            "metrics: [stats.frames]\noutput: out\n"));
  rhecs::BatchOptions options;
  rhecs::runBatch(spec, rhecs::test::testRegistry(), options);
  const fs::path csv = fs::path(spec.output) / "results.csv";
  const std::string whole = fileText(csv);
  const auto rows = linesOf(csv);
  ASSERT_EQ(rows.size(), 4u);
  for (const std::size_t cut : {std::size_t{1}, rows[3].size() - 8, rows[3].size()}) {  // mid-row, mid-field, no newline
    std::ofstream(csv, std::ios::trunc | std::ios::binary) << rows[0] + "\n" + rows[1] + "\n" + rows[2] + "\n" + rows[3].substr(0, cut);
    options.resume = true;
    std::vector<std::string> notices;
    options.notice = [&](const std::string& n) { notices.push_back(n); };
    std::size_t ran = 0;
    options.progress = [&](const rhecs::BatchResult&, std::size_t, std::size_t) { ++ran; };
    const auto results = rhecs::runBatch(spec, rhecs::test::testRegistry(), options);
    EXPECT_EQ(ran, 1u) << cut;
    ASSERT_EQ(results.size(), 3u);
    EXPECT_EQ(results[2].metrics[0], 5.0);
    ASSERT_EQ(notices.size(), 1u) << cut;
    EXPECT_NE(notices[0].find(csv.string() + ":4: its last row was cut short"), std::string::npos) << notices[0];
    const auto now = linesOf(csv);
    ASSERT_EQ(now.size(), 4u) << fileText(csv);
    for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(now[i], rows[i]);
    EXPECT_EQ(now[3].substr(0, now[3].rfind(',')), rows[3].substr(0, rows[3].rfind(',')));  // the same run, its own wall_s
    EXPECT_EQ(fileText(csv).back(), '\n');
  }
  // A field that is not a number: the file, the line and the column, for --resume and merge alike.
  std::ofstream(csv, std::ios::trunc) << rows[0] + "\n" + rows[1] + "\n0,4,,abc,ok,,0.1\n";
  options.notice = nullptr;
  try {
    rhecs::runBatch(spec, rhecs::test::testRegistry(), options);
    ADD_FAILURE() << "no error";
  } catch (const rhecs::BatchInputError& e) {
    EXPECT_NE(std::string(e.what()).find(csv.string() + ":3: column 'stats.frames': 'abc' is not a number"), std::string::npos) << e.what();
  }
  std::ofstream(csv, std::ios::trunc) << rows[0] + "\n" + rows[1] + "\n0,4,,4,ok,,1.5s\n";
  rhecs::BatchSpec merged = spec;
  merged.output += "_merged";
  try {
    rhecs::mergeBatchResults(merged, {csv.string()});
    ADD_FAILURE() << "no error";
  } catch (const rhecs::BatchInputError& e) {
    EXPECT_NE(std::string(e.what()).find(csv.string() + ":3: column 'wall_s': '1.5s' is not a number"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(fs::path(merged.output) / "results.csv"));
}

TEST(Batch, MergeRefusesWhatIsNotAResultsCsvOfThisBatchAndNeverLosesRuns) {
  const rhecs::BatchSpec spec = load(writeBatch("batch_merge_refuse", kBatch));
  rhecs::BatchOptions options;
  const auto full = rhecs::runBatch(spec, rhecs::test::testRegistry(), options);
  ASSERT_EQ(full.size(), 8u);
  const fs::path out = spec.output, csv = out / "results.csv", summary = out / "summary.csv";
  const std::string results_before = fileText(csv), summary_before = fileText(summary);
  const fs::path dir = out.parent_path(), empty = dir / "empty.csv";
  std::ofstream(empty).flush();
  rhecs::BatchSpec other = load(writeBatch("batch_merge_other", "base: base.yaml\nmetrics: [stats.frames]\noutput: out\n"));
  rhecs::runBatch(other, rhecs::test::testRegistry(), options);
  const std::string other_csv = other.output + "/results.csv";
  auto refused = [&](const std::vector<std::string>& inputs, const std::string& fragment) {
    try {
      rhecs::mergeBatchResults(spec, inputs);
      ADD_FAILURE() << "merged " << inputs[0];
    } catch (const rhecs::BatchInputError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
    EXPECT_EQ(fileText(csv), results_before);
    EXPECT_EQ(fileText(summary), summary_before);
  };
  refused({dir.string()}, dir.string() + ": not a regular file");
  refused({empty.string()}, empty.string() + ": empty");
  refused({other_csv}, other_csv + ":1: not a results.csv of this batch");
  refused({(dir / "none.csv").string()}, "none.csv: no such file");
  // A shard of 4 runs into the output that holds all 8: refused, the 8 kept.
  rhecs::BatchSpec shard = spec;
  shard.output += "_shard";
  options.shard_index = 0, options.shard_count = 2;
  rhecs::runBatch(shard, rhecs::test::testRegistry(), options);
  refused({shard.output + "/results.csv"}, "holds 8 runs, the merge only 4");
  // A merge of all 8 replaces the files by renaming new ones over them: a hard link to the old
  // ones keeps them whole (written in place, it would see the new text, or half of it).
  const fs::path old_csv = dir / "old_results.csv", old_summary = dir / "old_summary.csv";
  fs::remove(old_csv), fs::remove(old_summary);
  fs::create_hard_link(csv, old_csv), fs::create_hard_link(summary, old_summary);
  std::ofstream(csv, std::ios::app) << "";  // unchanged
  const auto merged = rhecs::mergeBatchResults(spec, {csv.string()});
  EXPECT_EQ(merged.size(), 8u);
  EXPECT_EQ(fs::hard_link_count(csv), 1u);
  EXPECT_EQ(fs::hard_link_count(summary), 1u);
  EXPECT_EQ(fileText(old_csv), results_before);
  EXPECT_EQ(fileText(old_summary), summary_before);
  for (const auto& entry : fs::directory_iterator(out))
    EXPECT_EQ(entry.path().filename().string().find(".tmp"), std::string::npos) << entry.path();
}

TEST(Batch, TheAbortRequestReachesEachRunsEngine) {
  // The second signal's flag, set: the run stops at once (Interrupted, not recorded), though no
  // stop was asked; without it the same run does all its 20 frames.
  const rhecs::BatchSpec spec = load(writeBatch("batch_abort", "base: base.yaml\nmetrics: [stats.frames]\noutput: out\n"));
  const rhecs::BatchRun run = rhecs::expandBatch(spec).at(0);
  rhecs::BatchOptions options;
  EXPECT_EQ(rhecs::runBatchOne(spec, run, rhecs::test::testRegistry(), options).status, "ok");
  const std::atomic<bool> abort{true};
  options.abort_request = &abort;
  const rhecs::BatchResult r = rhecs::runBatchOne(spec, run, rhecs::test::testRegistry(), options);
  EXPECT_EQ(r.status, "interrupted");
  EXPECT_LT(r.metrics[0], 20);
}
