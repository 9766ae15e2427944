// The rhecs tool as a user meets it: exit codes, messages, the default pipeline's result.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <complex>
#include <fcntl.h>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <optional>
#include <regex>
#include <sstream>
#include <thread>

#include "scratch.hpp"
#include "rhecs/engine/plugin.hpp"

namespace fs = std::filesystem;

namespace {

struct Result {
  int exit_code = -1;
  std::string out, err;
};

fs::path scratch() { return rhecs::test::scratchDir("cli"); }
using rhecs::test::slurp;

fs::path writeFile(const std::string& name, const std::string& text) {
  fs::path p = scratch() / name;
  std::ofstream(p) << text;
  return p;
}

/// Runs the rhecs tool with args; `interrupt_after_ms` > 0 sends `signals` (SIGINT), 20 ms apart,
/// that long after `started` is on its stderr. Fails the test (and kills the child) if it has not
/// ended within 30 s.
Result runTool(std::vector<std::string> args, int interrupt_after_ms = 0, const std::string& started = "rhecs: running ",
               const std::vector<int>& signals = {SIGINT}) {
  static int counter = 0;
  rhecs::test::ToolProcess tool(scratch(), args, "run" + std::to_string(counter++));
  if (interrupt_after_ms > 0 && tool.waitForLog(started, std::chrono::seconds(30))) {
    std::this_thread::sleep_for(std::chrono::milliseconds(interrupt_after_ms));
    for (std::size_t i = 0; i < signals.size(); ++i) {
      if (i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
      tool.signal(signals[i]);
    }
  }
  const std::optional<int> code = tool.wait(std::chrono::seconds(30));
  if (!code) {
    ADD_FAILURE() << "rhecs did not end within 30 s";
    return {};  // the ToolProcess kills it
  }
  return {*code, tool.out(), tool.err()};
}

const std::string kDefault = std::string(RHECS_SOURCE_DIR) + "/pipelines/signal_filter.yaml";
const std::string kTestPlugins = "--plugin-path=" RHECS_TEST_PLUGIN_DIR;

}  // namespace

TEST(Cli, DefaultPipelineRunsAndMatchesTheFilterTheory) {
  fs::path stats = scratch() / "stats.json";
  Result r = runTool({"run", kDefault, "--stats", stats.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("600 frames in"), std::string::npos) << r.out;
  const auto json = nlohmann::json::parse(slurp(stats));
  EXPECT_EQ(json["status"], "completed");
  EXPECT_FALSE(json.contains("error"));
  // Every frame has a command latency (the filter is not a sink), and the process its memory.
  EXPECT_EQ(json["command_latency"]["frames"], 600);
  EXPECT_GT(json["command_latency"]["p99_us"].get<double>(), 0.0);
  EXPECT_FALSE(json["command_latency"]["bins"].empty());
  EXPECT_GT(json["peak_rss_mb"].get<double>(), 1.0);
  EXPECT_GT(json["rss_mb"].get<double>(), 1.0);
  double rms = NAN;
  for (const auto& stage : json["stages"])
    if (stage["name"] == "check") rms = stage["summary"]["rms_error"].get<double>();
  // Independent truth: a 1 Hz unit sine through y += a (x - y), a = 1 - exp(-2 pi 4/60), sampled
  // at 60 Hz, plus N(0, 0.2^2) noise. Steady-state error = sine * (H - 1) and filtered noise of
  // variance sigma^2 a / (2 - a).
  const double a = 1 - std::exp(-2 * std::numbers::pi * 4.0 / 60.0), w = 2 * std::numbers::pi / 60.0;
  const std::complex<double> h = a / (1.0 - (1 - a) * std::exp(std::complex<double>(0, -w)));
  const double sine_part = std::norm(h - 1.0) / 2, noise_part = 0.04 * a / (2 - a);
  const double theory = std::sqrt(sine_part + noise_part);
  // 540 compared samples of noise correlated over ~1/a frames: the variance estimate's relative
  // standard error is about sqrt(2 a / 540) of the noise part, i.e. ~1.6 % of the RMS; 5 % is ~3 sigma.
  EXPECT_NEAR(rms, theory, 0.05 * theory) << "theory " << theory;
}

TEST(Cli, SetOverridesAndFramesOption) {
  Result r = runTool({"run", kDefault, "--frames", "120", "--set", "stages.noisy.params.sigma=0"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("120 frames in"), std::string::npos) << r.out;
}

TEST(Cli, InvalidPipelineExitsTwoWithLocations) {
  fs::path bad = writeFile("bad.yaml", "stages:\n  sine: { type: signal.sine, params: { amplitud: 2 } }\n");
  Result r = runTool({"validate", bad.string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(bad.string() + ":2:40: error: unknown parameter 'amplitud'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("did you mean 'amplitude'"), std::string::npos);
  EXPECT_NE(r.err.find("1 error in"), std::string::npos);
  r = runTool({"run", bad.string()});
  EXPECT_EQ(r.exit_code, 2);
  r = runTool({"run", kDefault, "--set", "stages.noisy.params.sigma=-1"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--set stages.noisy.params.sigma=-1: error:"), std::string::npos) << r.err;
}

TEST(Cli, ValidateAcceptsTheDefault) {
  Result r = runTool({"validate", kDefault});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("ok (4 stages, 0 resources)"), std::string::npos);
}

TEST(Cli, ARunFailureExitsOneNamingStageAndFrame) {
  fs::path p = writeFile("fail.yaml", R"(stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { in: src.value }, params: { throw_at: 5 } }
)");
  Result r = runTool({kTestPlugins, "run", p.string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("rhecs: stage 'sink' (test.sink) failed on frame 5: boom at frame 5"), std::string::npos) << r.err;
}

TEST(Cli, CtrlCStopsARealtimeRunCleanly) {
  fs::path p = writeFile("forever.yaml", R"(resources:
  dev: { type: test.device }
stages:
  src: { type: test.source }
  act: { type: test.actuator, in: { in: src.value }, params: { device: dev } }
run: { frames: 0, clock: realtime, rate_hz: 100 }
)");
  Result r = runTool({"run", p.string(), kTestPlugins}, 200);
  EXPECT_EQ(r.exit_code, 130) << r.err;
  EXPECT_NE(r.err.find("rhecs: interrupted by SIGINT after"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("devices stopped safely"), std::string::npos) << r.err;
  EXPECT_NE(r.out.find("frames in"), std::string::npos) << "the statistics are still printed";
  // SIGTERM (Slurm, systemd, docker stop) is a clean stop too, exit 128 + 15.
  Result term = runTool({"run", p.string(), kTestPlugins}, 200, "rhecs: running ", {SIGTERM});
  EXPECT_EQ(term.exit_code, 143) << term.err;
  EXPECT_NE(term.err.find("rhecs: interrupted by SIGTERM after"), std::string::npos) << term.err;
  // A second signal stops at once, still stopping the devices; the exit status is the first's.
  // Both arrive while the first frame's source is busy (2 s), so the run is still there for them.
  Result twice = runTool({"run", p.string(), kTestPlugins, "--set", "stages.src.params.spin_us=2000000"}, 200,
                         "rhecs: running ", {SIGTERM, SIGINT});
  EXPECT_EQ(twice.exit_code, 143) << twice.err;
  EXPECT_NE(twice.err.find("(a second signal: the frames in flight cut short); devices stopped safely"), std::string::npos)
      << twice.err;
}

TEST(Cli, DescribeShowsPortsAndParameters) {
  Result r = runTool({"describe", "signal.lowpass"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* s : {"Stage signal.lowpass", "in  <double>", "out  <double>", "cutoff_hz  (double)",
                        "default: '5'", "range: [1e-06, 1e+06]", "unit: Hz", "stateful"})
    EXPECT_NE(r.out.find(s), std::string::npos) << s << "\n" << r.out;
  r = runTool({"describe", "lowpass"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("did you mean: signal.lowpass"), std::string::npos) << r.err;
}

TEST(Cli, StagesVerboseShowsTheLoadReport) {
  Result r = runTool({"--plugin-path", RHECS_BAD_PLUGIN_DIR, "stages", "-v"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("Plugin search path (in order):\n  " RHECS_BAD_PLUGIN_DIR), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("wrong_abi.so: NOT LOADED"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("! ABI version mismatch"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("+ stage signal.sine"), std::string::npos) << r.out;
  r = runTool({"--plugin-path", RHECS_BAD_PLUGIN_DIR, "stages"});
  EXPECT_NE(r.err.find("warning: " RHECS_BAD_PLUGIN_DIR "/not_a_plugin.so: not a rhecs plugin"), std::string::npos) << r.err;
}

TEST(Cli, GraphPrintsDotWithPortTypes) {
  Result r = runTool({"graph", kDefault});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out.rfind("digraph \"signal_filter\"", 0), 0u);
  EXPECT_NE(r.out.find("\"sine\" -> \"noisy\" [label=\"value → in\\ndouble\"]"), std::string::npos) << r.out;
}

TEST(Cli, UsageErrorsExitTwo) {
  EXPECT_EQ(runTool({}).exit_code, 2);
  EXPECT_EQ(runTool({"fly"}).exit_code, 2);
  EXPECT_EQ(runTool({"run"}).exit_code, 2);
  EXPECT_EQ(runTool({"run", kDefault, "--bogus"}).exit_code, 2);
  EXPECT_EQ(runTool({"run", "/no/such/file.yaml"}).exit_code, 2);
  EXPECT_EQ(runTool({"run", "a.yaml", "b.yaml"}).exit_code, 2);
  EXPECT_EQ(runTool({"--plugin-path"}).exit_code, 2);
  EXPECT_EQ(runTool({"batch", "--jobs", "0", "b.yaml"}).exit_code, 2);
  EXPECT_EQ(runTool({"batch", "--shard", "2/2", "b.yaml"}).exit_code, 2);
  EXPECT_EQ(runTool({"batch", "merge", "b.yaml"}).exit_code, 2);
  for (const std::string cmd : {"run", "validate", "stages", "describe", "graph", "batch", "batch merge", "batch report"}) {
    std::vector<std::string> args = {cmd.substr(0, cmd.find(' '))};
    if (cmd.find(' ') != std::string::npos) args.push_back(cmd.substr(cmd.find(' ') + 1));
    args.push_back("--help");
    Result r = runTool(args);
    EXPECT_EQ(r.exit_code, 0);
    EXPECT_NE(r.out.find("usage: rhecs " + cmd), std::string::npos) << cmd;
  }
}

TEST(Cli, BatchRunsTheCombinationsTabulatesAndPlots) {
  // The low-pass filter's cutoff swept over two noise seeds: the table, both CSVs, the plots,
  // and each run's metric the same as the pipeline run alone with those overrides.
  const fs::path dir = scratch() / "batch";
  fs::create_directories(dir);
  {
    std::ofstream(dir / "b.yaml") << "base: " << kDefault << "\n"
                                  << "vary:\n  - { name: cutoff, path: stages.smooth.params.cutoff_hz, values: [2, 8] }\n"
                                     "repeat: { path: stages.noisy.params.seed, seeds: [1, 2] }\n"
                                     "metrics: [check.rms_error]\noutput: out\n";
  }
  Result r = runTool({"batch", (dir / "b.yaml").string(), "--jobs", "2"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("4 runs, 0 failed"), std::string::npos) << r.out;
  // The batch's peak resident memory: a plausible figure (a process with the plugins is over 10 MB).
  const auto rss_at = r.out.find("peak RSS ");
  ASSERT_NE(rss_at, std::string::npos) << r.out;
  const double rss_mb = std::stod(r.out.substr(rss_at + 9));
  EXPECT_GT(rss_mb, 10.0) << r.out;
  EXPECT_LT(rss_mb, 4096.0) << r.out;
  EXPECT_TRUE(fs::exists(dir / "out" / "results.csv"));
  EXPECT_TRUE(fs::exists(dir / "out" / "summary.csv"));
  EXPECT_GT(fs::file_size(dir / "out" / "check.rms_error.box.png"), 1000u);
  EXPECT_GT(fs::file_size(dir / "out" / "check.rms_error.box.svg"), 1000u);
  // Its report: the page of the folder (tests/unit/test_batch_plots.cpp reads it); a folder that
  // is no batch's output is refused, exit 2, naming what is missing.
  Result report = runTool({"batch", "report", (dir / "out").string()});
  EXPECT_EQ(report.exit_code, 0) << report.err;
  EXPECT_EQ(report.out, "report: " + (dir / "out" / "report.html").string() + "\n");
  EXPECT_GT(fs::file_size(dir / "out" / "report.html"), 1000u);
  Result not_one = runTool({"batch", "report", dir.string()});
  EXPECT_EQ(not_one.exit_code, 2);
  EXPECT_NE(not_one.err.find((dir / "batch.yaml").string() + ": no such file"), std::string::npos) << not_one.err;
  // Each row is what `rhecs run` gives for that combination on its own.
  Result one = runTool({"run", kDefault, "--set", "stages.smooth.params.cutoff_hz=8", "--set", "stages.noisy.params.seed=2"});
  ASSERT_EQ(one.exit_code, 0) << one.err;
  const auto at = one.out.find("check.rms_error = ");
  ASSERT_NE(at, std::string::npos) << one.out;
  const double alone = std::stod(one.out.substr(at + 18));
  std::ifstream in(dir / "out" / "results.csv");
  bool found = false;
  for (std::string row; std::getline(in, row);) {
    std::vector<std::string> cell;
    std::stringstream ss(row);
    for (std::string c; std::getline(ss, c, ',');) cell.push_back(c);
    if (cell.size() >= 5 && cell[1] == "8" && cell[2] == "2") {
      found = true;
      EXPECT_NEAR(std::stod(cell[3]), alone, 1e-6 * alone) << row;
    }
  }
  EXPECT_TRUE(found);
  // A bad override path is reported at its axis, and nothing runs.
  {
    std::ofstream(dir / "bad.yaml") << "base: " << kDefault << "\n"
                                    << "vary:\n  - { name: c, path: stages.smooth.params.cutof_hz, values: [2] }\n"
                                       "metrics: [check.rms_error]\noutput: out_bad\n";
  }
  Result bad = runTool({"batch", (dir / "bad.yaml").string()});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("bad.yaml:3:5"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("cutof_hz"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(dir / "out_bad" / "results.csv"));
}

TEST(Cli, VersionNamesTheProjectVersionAndThePluginAbi) {
  Result r = runTool({"--version"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  // Both numbers from where they are defined: project() in CMake, kPluginAbiVersion in plugin.hpp.
  EXPECT_EQ(r.out, "rhecs " RHECS_PROJECT_VERSION " (plugin ABI " + std::to_string(rhecs::kPluginAbiVersion) + ")\n");
}

namespace {

/// A source, a stage that logs an info and a warn line on frames 0, 2, 4 with its tag, and a task
/// that fails on `fail_at` (-1: never).
fs::path loggingPipeline(const std::string& name, int fail_at) {
  return writeFile(name, "stages:\n  src:    { type: test.source }\n"
                         "  logger: { type: test.logger, in: { in: src.value }, params: { every: 2, tag: t } }\n"
                         "  task:   { type: test.task, in: { in: logger.out }, params: { fail_at: " + std::to_string(fail_at) +
                         " } }\nrun: { frames: 6 }\n");
}

std::vector<std::string> linesOf(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  for (std::string l; std::getline(ss, l);) out.push_back(l);
  return out;
}

std::size_t countLines(const std::string& text, const std::string& prefix) {
  std::size_t n = 0;
  for (const std::string& l : linesOf(text)) n += l.rfind(prefix, 0) == 0;
  return n;
}

}  // namespace

TEST(Cli, LogLevelAndQuietChooseTheLinesShown) {
  const fs::path p = loggingPipeline("logging.yaml", -1);
  Result r = runTool({kTestPlugins, "run", p.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(countLines(r.err, "info  logger frame "), 3u) << r.err;  // frames 0, 2, 4 of 6
  EXPECT_EQ(countLines(r.err, "info  logger frame 2: info line, tag t"), 1u) << r.err;
  EXPECT_EQ(countLines(r.err, "warn  logger frame "), 3u) << r.err;
  EXPECT_EQ(countLines(r.err, "debug "), 0u) << r.err;
  r = runTool({kTestPlugins, "run", p.string(), "--quiet"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(countLines(r.err, "info  "), 0u) << r.err;
  EXPECT_EQ(countLines(r.err, "warn  logger frame "), 3u) << r.err;
  r = runTool({kTestPlugins, "run", p.string(), "--log-level", "debug"});
  EXPECT_EQ(countLines(r.err, "debug logger: debug at construction, tag t"), 1u) << r.err;
  EXPECT_EQ(countLines(r.err, "info  logger frame "), 3u) << r.err;
  r = runTool({kTestPlugins, "run", p.string(), "--log-level=off"});
  EXPECT_EQ(countLines(r.err, "warn  "), 0u) << r.err;
  // A level that does not exist is bad usage, and the message names the valid ones.
  r = runTool({kTestPlugins, "run", p.string(), "--log-level", "loud"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("'loud' is not a log level (valid: debug, info, warn, error, off)"), std::string::npos) << r.err;
  EXPECT_EQ(runTool({"batch", "b.yaml", "--log-level", "loud"}).exit_code, 2);
}

TEST(Cli, ATaskThatFailsExitsOneWithTheReasonLast) {
  const fs::path p = loggingPipeline("task_fails.yaml", 5);
  const fs::path stats = scratch() / "task_fails.json";
  Result r = runTool({kTestPlugins, "run", p.string(), "--stats", stats.string()});
  EXPECT_EQ(r.exit_code, 1);
  const auto lines = linesOf(r.err);
  ASSERT_FALSE(lines.empty());
  EXPECT_EQ(lines.back(), "rhecs: the task failed: stage 'task' (test.task), frame 5: the target was lost at frame 5") << r.err;
  EXPECT_NE(r.out.find("6 frames in"), std::string::npos) << "the statistics are still printed\n" << r.out;
  const auto json = nlohmann::json::parse(slurp(stats));
  EXPECT_EQ(json["status"], "task failed");
  EXPECT_EQ(json["error"], "stage 'task' (test.task), frame 5: the target was lost at frame 5");
}

TEST(Cli, BatchWritesEachRunsLinesToItsOwnLog) {
  // Two tags × a task that fails at frame 3 or never: four runs, each logging with its own tag.
  const fs::path dir = scratch() / "batch_logs";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path base = loggingPipeline("batch_logs_base.yaml", -1);
  std::ofstream(dir / "b.yaml") << "base: " << base.string() << "\n"
                                << "vary:\n  - { name: tag, path: stages.logger.params.tag, values: [alpha, beta] }\n"
                                   "  - { name: fail_at, path: stages.task.params.fail_at, values: [-1, 3] }\n"
                                   "metrics: [stats.frames]\noutput: out\n";
  Result r = runTool({kTestPlugins, "batch", (dir / "b.yaml").string(), "--jobs", "2"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("4 runs, 2 failed"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("logs/run-NNNN.log"), std::string::npos) << r.out;
  EXPECT_EQ(r.err.find("info line"), std::string::npos) << "the stages' lines are in the logs only\n" << r.err;
  EXPECT_EQ(r.out.find("info line"), std::string::npos) << r.out;
  // Runs in results.csv order: alpha -1, alpha 3, beta -1, beta 3.
  const char* tags[] = {"alpha", "alpha", "beta", "beta"};
  for (int i = 0; i < 4; ++i) {
    const std::string log = slurp(dir / "out" / "logs" / ("run-000" + std::to_string(i) + ".log"));
    const bool fails = i % 2 == 1;  // frames 0, 2 logged before the task fails at 3; 0, 2, 4 otherwise
    EXPECT_EQ(countLines(log, "info  logger frame "), fails ? 2u : 3u) << i << "\n" << log;
    EXPECT_EQ(countLines(log, "warn  logger frame "), fails ? 2u : 3u) << i << "\n" << log;
    EXPECT_EQ(countLines(log, "info  logger frame 0: info line, tag " + std::string(tags[i])), 1u) << i << "\n" << log;
    EXPECT_EQ(log.find(tags[3 - i]), std::string::npos) << "another run's line in run " << i << "\n" << log;
  }
  EXPECT_FALSE(fs::exists(dir / "out" / "logs" / "run-0004.log"));
  // --quiet: only the warnings.
  r = runTool({kTestPlugins, "batch", (dir / "b.yaml").string(), "--quiet", "--output", (dir / "quiet").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string log = slurp(dir / "quiet" / "logs" / "run-0000.log");
  EXPECT_EQ(countLines(log, "info  "), 0u) << log;
  EXPECT_EQ(countLines(log, "warn  logger frame "), 3u) << log;
}

TEST(Cli, CtrlCStopsABatchAndLeavesTheUnfinishedRunsForResume) {
  // Two realtime runs at once: one of 5 frames, one without end. Ctrl-C after the first is recorded.
  const fs::path dir = scratch() / "batch_interrupt";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path base = writeFile("batch_interrupt_base.yaml", "resources:\n  dev: { type: test.device }\nstages:\n"
                                                               "  src: { type: test.source }\n"
                                                               "  act: { type: test.actuator, in: { in: src.value }, params: { device: dev } }\n"
                                                               "run: { frames: 0, clock: realtime, rate_hz: 100 }\n");
  std::ofstream(dir / "b.yaml") << "base: " << base.string() << "\n"
                                << "vary:\n  - { name: frames, path: run.frames, values: [5, 0] }\n"
                                   "metrics: [stats.frames]\noutput: out\n";
  Result r = runTool({kTestPlugins, "batch", (dir / "b.yaml").string(), "--jobs", "2"}, 200, "[1/2]");
  EXPECT_EQ(r.exit_code, 130) << r.err;
  const auto lines = linesOf(r.err);
  ASSERT_FALSE(lines.empty());
  EXPECT_EQ(lines.back(), "rhecs: interrupted by SIGINT: 1 runs in results.csv, the others run with --resume") << r.err;
  const auto rows = linesOf(slurp(dir / "out" / "results.csv"));
  ASSERT_EQ(rows.size(), 2u) << "the header and the finished run only";
  EXPECT_EQ(rows[1].rfind("0,5,,5,ok,", 0), 0u) << rows[1];
  EXPECT_NE(r.out.find("1 runs, 0 failed"), std::string::npos) << r.out;
}

namespace {

/// A batch of two realtime runs at once, one of 5 frames, one without end, on a test device.
fs::path endlessBatch(const std::string& name) {
  const fs::path dir = scratch() / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path base = writeFile(name + "_base.yaml", "resources:\n  dev: { type: test.device }\nstages:\n"
                                                       "  src: { type: test.source }\n"
                                                       "  act: { type: test.actuator, in: { in: src.value }, params: { device: dev } }\n"
                                                       "run: { frames: 0, clock: realtime, rate_hz: 100 }\n");
  std::ofstream(dir / "b.yaml") << "base: " << base.string() << "\n"
                                << "vary:\n  - { name: frames, path: run.frames, values: [5, 0] }\n"
                                   "metrics: [stats.frames]\noutput: out\n";
  return dir;
}

}  // namespace

TEST(Cli, SigtermStopsABatchLikeCtrlCAndExits143) {
  // Once and twice (the second cuts the frames in flight short): the finished run is kept, the
  // endless one stopped and left for --resume, which then runs it (and only it) again.
  for (const std::vector<int>& signals : {std::vector<int>{SIGTERM}, std::vector<int>{SIGTERM, SIGTERM}}) {
    const fs::path dir = endlessBatch("batch_sigterm" + std::to_string(signals.size()));
    Result r = runTool({kTestPlugins, "batch", (dir / "b.yaml").string(), "--jobs", "2"}, 200, "[1/2]", signals);
    EXPECT_EQ(r.exit_code, 143) << r.err;
    const auto lines = linesOf(r.err);
    ASSERT_FALSE(lines.empty());
    EXPECT_EQ(lines.back(), "rhecs: interrupted by SIGTERM: 1 runs in results.csv, the others run with --resume") << r.err;
    const auto rows = linesOf(slurp(dir / "out" / "results.csv"));
    ASSERT_EQ(rows.size(), 2u) << "the header and the finished run only";
    EXPECT_EQ(rows[1].rfind("0,5,,5,ok,", 0), 0u) << rows[1];
    EXPECT_EQ(slurp(dir / "out" / "results.csv").back(), '\n');
  }
}

TEST(Cli, BatchCapsJobsAndRefusesWhatItCannotDo) {
  const fs::path dir = scratch() / "batch_refuse";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "b.yaml") << "base: " << kDefault << "\n"
                                << "vary:\n  - { name: f, path: run.frames, values: [10, 20, 30, 40] }\n"
                                   "metrics: [stats.frames]\noutput: out\n";
  const std::string batch = (dir / "b.yaml").string();
  Result r = runTool({"batch", batch, "--jobs", "100000"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("rhecs: --jobs 100000 capped to 4"), std::string::npos) << r.err;
  EXPECT_NE(r.out.find("4 runs, 0 failed"), std::string::npos) << r.out;
  EXPECT_EQ(runTool({"batch", batch, "--jobs", "-1"}).exit_code, 2);
  const std::string results = slurp(dir / "out" / "results.csv");
  // A batch too large: at its axis, with the way to allow it.
  std::ofstream(dir / "big.yaml") << "base: " << kDefault << "\nrepeat: { path: stages.noisy.params.seed, count: 1000000000000 }\n"
                                     "metrics: [stats.frames]\noutput: out_big\n";
  r = runTool({"batch", (dir / "big.yaml").string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("big.yaml:2:50: error: 'count: 1000000000000' makes more than 100000 runs"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--max-runs N"), std::string::npos) << r.err;
  EXPECT_EQ(runTool({"batch", (dir / "big.yaml").string(), "--max-runs", "0"}).exit_code, 2);
  // Merge: a folder, an empty file, a field that is not a number: refused, results.csv kept.
  std::ofstream(dir / "empty.csv").flush();
  std::ofstream(dir / "bad.csv") << linesOf(results)[0] << "\n0,10,,ten,ok,,0.1\n";
  for (const auto& [input, why] : std::vector<std::pair<fs::path, std::string>>{
           {dir, ": not a regular file"}, {dir / "empty.csv", ": empty"}, {dir / "bad.csv", ":2: column 'stats.frames': 'ten' is not a number"}}) {
    r = runTool({"batch", "merge", batch, input.string()});
    EXPECT_EQ(r.exit_code, 2) << input;
    EXPECT_NE(r.err.find("rhecs: " + input.string() + why), std::string::npos) << r.err;
    EXPECT_EQ(slurp(dir / "out" / "results.csv"), results);
  }
  // --resume with such a results.csv: the same message, exit 2, nothing run.
  fs::copy_file(dir / "bad.csv", dir / "out" / "results.csv", fs::copy_options::overwrite_existing);
  r = runTool({"batch", batch, "--resume"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("results.csv:2: column 'stats.frames': 'ten' is not a number"), std::string::npos) << r.err;
}

TEST(Cli, AFileThatIsNoRegularFileIsRefusedNotRead) {
  // A FIFO blocked the loader for ever (and /dev/zero would fill the memory): each is refused
  // before it is opened, naming the file and what it is.
  const fs::path dir = scratch() / "not_regular";
  fs::remove_all(dir);
  fs::create_directories(dir / "folder.yaml");
  ASSERT_EQ(mkfifo((dir / "fifo.yaml").c_str(), 0644), 0);
  for (const auto& [file, what] : {std::pair{dir / "fifo.yaml", "not a regular file (a device or a pipe)"},
                                   std::pair{dir / "folder.yaml", "not a regular file (a folder)"}}) {
    Result r = runTool({"validate", file.string()});
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_NE(r.err.find(file.string() + ": error: cannot load the pipeline file: " + what), std::string::npos) << r.err;
    std::ofstream(dir / "b.yaml") << "base: " << file.string() << "\nvary: []\nmetrics: [stats.frames]\noutput: out\n";
    r = runTool({"batch", (dir / "b.yaml").string()});
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
  }
}

TEST(Cli, ARhecsPluginPathFolderThatIsMissingIsAWarning) {
  ::setenv("RHECS_PLUGIN_PATH", "/nonexistent/rhecs-plugins", 1);
  Result r = runTool({"validate", kDefault});
  ::unsetenv("RHECS_PLUGIN_PATH");
  EXPECT_EQ(r.exit_code, 0) << r.err;  // the variable may be set for every shell: not an error
  EXPECT_NE(r.err.find("rhecs: warning: RHECS_PLUGIN_PATH names '/nonexistent/rhecs-plugins', which is not a folder; ignored"),
            std::string::npos) << r.err;
}

TEST(Cli, ABatchOutputThatCannotHoldItsResultsIsBadInput) {
  // A results.csv that is a folder was an "internal error", exit 1, after the runs were set up.
  const fs::path dir = scratch() / "batch_output_taken";
  fs::remove_all(dir);
  fs::create_directories(dir / "out" / "results.csv");
  std::ofstream(dir / "b.yaml") << "base: " << kDefault << "\nvary:\n  - { name: frames, path: run.frames, values: [5] }\n"
                                << "metrics: [stats.frames]\noutput: out\n";
  std::ofstream(dir / "file") << "x";
  for (const bool resume : {false, true}) {
    std::vector<std::string> args = {"batch", (dir / "b.yaml").string()};
    if (resume) args.push_back("--resume");
    Result r = runTool(args);
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_NE(r.err.find((dir / "out" / "results.csv").string() + ": not a regular file"), std::string::npos) << r.err;
  }
  Result r = runTool({"batch", (dir / "b.yaml").string(), "--output", (dir / "file").string()});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find((dir / "file").string() + ": not a folder"), std::string::npos) << r.err;
}

TEST(Cli, APluginPathThatIsNoFolderIsAnError) {
  const std::string missing = (scratch() / "no_such_plugins").string();
  for (const std::vector<std::string>& args : {std::vector<std::string>{"--plugin-path", missing, "validate", kDefault},
                                              std::vector<std::string>{"stages", "--plugin-path=" + missing},
                                              std::vector<std::string>{"--plugin-path", missing, "batch", "b.yaml"}}) {
    Result r = runTool(args);
    EXPECT_EQ(r.exit_code, 2) << args[0] << " " << args[1] << " " << args[2];
    EXPECT_NE(r.err.find("no such folder '" + missing + "'"), std::string::npos) << r.err;
  }
  EXPECT_EQ(runTool({"--plugin-path", RHECS_TEST_PLUGIN_DIR, "validate", kDefault}).exit_code, 0);
}

TEST(Cli, TwoRunsOnOneRecordingPathAtOnceTheSecondIsRefused) {
  // Both used to exit 0, one recording silently lost. The first holds the file while it runs;
  // the second is refused at its start, naming the file, exit 1; the first's recording is whole.
  const fs::path csv = scratch() / "shared_recording.csv";
  const std::string pick = std::string(RHECS_SOURCE_DIR) + "/pipelines/sim_pick_place.yaml";
  const std::string record = "stages.record.params.csv=" + csv.string();
  Result first_run;
  std::thread first([&] { first_run = runTool({"run", pick, "--quiet", "--set", record, "--set", "run.clock=realtime"}); });
  // Wait until the first run holds the file (its .partial exists), then start the second.
  for (int i = 0; i < 2000 && !fs::exists(fs::path(csv.string() + ".partial")); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  Result second = runTool({"run", pick, "--quiet", "--set", record});
  first.join();
  EXPECT_EQ(second.exit_code, 1) << second.err;
  EXPECT_NE(second.err.find("another run is writing '" + csv.string() + "'"), std::string::npos) << second.err;
  ASSERT_EQ(first_run.exit_code, 0) << first_run.err;
  // The first run's whole recording: a header and a row per frame the engine counted (a realtime
  // run drops frames when the machine is slow, under a sanitizer say; those have no row).
  const auto at = first_run.out.find(" frames in ");
  ASSERT_NE(at, std::string::npos) << first_run.out;
  const int frames = std::stoi(first_run.out.substr(first_run.out.rfind('\n', at) + 1));
  std::ifstream in(csv);
  int rows = 0;
  for (std::string line; std::getline(in, line);) ++rows;
  EXPECT_GT(frames, 100);
  EXPECT_EQ(rows, frames + 1);
}

TEST(Cli, KeysCreateWritesAPublicAndAPrivateKeyFileAndKeepsAnExistingPair) {
  const fs::path dir = scratch() / "keys";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string path = (dir / "camera_pc").string();
  Result r = runTool({"keys", "create", path});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // The public key printed is the one in both files; only the secret file is the owner's alone.
  std::smatch m;
  ASSERT_TRUE(std::regex_search(r.out, m, std::regex("public key (\\S{40})\\n"))) << r.out;
  const std::string pub = rhecs::test::slurp(dir / "camera_pc.key"), sec = rhecs::test::slurp(dir / "camera_pc.key_secret");
  EXPECT_NE(pub.find("public-key = \"" + m[1].str() + "\""), std::string::npos) << pub;
  EXPECT_EQ(pub.find("secret-key"), std::string::npos) << pub;
  EXPECT_NE(sec.find("public-key = \"" + m[1].str() + "\""), std::string::npos) << sec;
  EXPECT_NE(sec.find("secret-key = \""), std::string::npos);
  EXPECT_EQ(fs::status(dir / "camera_pc.key_secret").permissions() & (fs::perms::group_all | fs::perms::others_all), fs::perms::none);
  // Again: refused, the pair kept as it was.
  Result again = runTool({"keys", "create", path});
  EXPECT_EQ(again.exit_code, 2);
  EXPECT_NE(again.err.find("camera_pc.key exists: kept"), std::string::npos) << again.err;
  EXPECT_EQ(rhecs::test::slurp(dir / "camera_pc.key_secret"), sec);
}
