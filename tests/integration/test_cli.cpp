// The rhecs tool as a user meets it: exit codes, messages, the default pipeline's result.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <complex>
#include <fcntl.h>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>
#include <thread>

extern char** environ;
namespace fs = std::filesystem;

namespace {

struct Result {
  int exit_code = -1;
  std::string out, err;
};

fs::path scratch() {
  fs::path d = fs::temp_directory_path() / ("rhecs_cli_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

fs::path writeFile(const std::string& name, const std::string& text) {
  fs::path p = scratch() / name;
  std::ofstream(p) << text;
  return p;
}

/// Runs rhecs with args; `interrupt_after_ms` > 0 sends SIGINT after that long. Fails the test
/// (and kills the child) if it has not ended within 30 s.
Result rhecs(std::vector<std::string> args, int interrupt_after_ms = 0) {
  static int counter = 0;
  fs::path out = scratch() / ("out" + std::to_string(counter)), err = scratch() / ("err" + std::to_string(counter++));
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&actions, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::vector<std::string> all = {RHECS_BINARY};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid;
  EXPECT_EQ(posix_spawn(&pid, RHECS_BINARY, &actions, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&actions);
  Result r;
  int status = 0;
  auto start = std::chrono::steady_clock::now();
  bool interrupted = false;
  for (;;) {
    pid_t done = waitpid(pid, &status, WNOHANG);
    if (done == pid) break;
    auto elapsed = std::chrono::steady_clock::now() - start;
    // Interrupt once the run has started (it says so on stderr), and the given time later.
    if (interrupt_after_ms > 0 && !interrupted && elapsed > std::chrono::milliseconds(interrupt_after_ms) &&
        slurp(err).find("rhecs: running ") != std::string::npos) {
      kill(pid, SIGINT);
      interrupted = true;
    }
    if (elapsed > std::chrono::seconds(30)) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      ADD_FAILURE() << "rhecs did not end within 30 s";
      return r;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);  // killed: negative
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

const std::string kDefault = std::string(RHECS_SOURCE_DIR) + "/pipelines/signal_filter.yaml";
const std::string kTestPlugins = "--plugin-path=" RHECS_TEST_PLUGIN_DIR;

}  // namespace

TEST(Cli, DefaultPipelineRunsAndMatchesTheFilterTheory) {
  fs::path stats = scratch() / "stats.json";
  Result r = rhecs({"run", kDefault, "--stats", stats.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("600 frames in"), std::string::npos) << r.out;
  std::string json = slurp(stats);
  auto at = json.find("\"rms_error\": ");
  ASSERT_NE(at, std::string::npos) << json;
  double rms = std::stod(json.substr(at + 13));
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
  Result r = rhecs({"run", kDefault, "--frames", "120", "--set", "stages.noisy.params.sigma=0"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("120 frames in"), std::string::npos) << r.out;
}

TEST(Cli, InvalidPipelineExitsTwoWithLocations) {
  fs::path bad = writeFile("bad.yaml", "stages:\n  sine: { type: signal.sine, params: { amplitud: 2 } }\n");
  Result r = rhecs({"validate", bad.string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(bad.string() + ":2:40: error: unknown parameter 'amplitud'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("did you mean 'amplitude'"), std::string::npos);
  EXPECT_NE(r.err.find("1 error in"), std::string::npos);
  r = rhecs({"run", bad.string()});
  EXPECT_EQ(r.exit_code, 2);
  r = rhecs({"run", kDefault, "--set", "stages.noisy.params.sigma=-1"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--set stages.noisy.params.sigma=-1: error:"), std::string::npos) << r.err;
}

TEST(Cli, ValidateAcceptsTheDefault) {
  Result r = rhecs({"validate", kDefault});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("ok (4 stages, 0 resources)"), std::string::npos);
}

TEST(Cli, ARunFailureExitsOneNamingStageAndFrame) {
  fs::path p = writeFile("fail.yaml", R"(stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { in: src.value }, params: { throw_at: 5 } }
)");
  Result r = rhecs({kTestPlugins, "run", p.string()});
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
  Result r = rhecs({"run", p.string(), kTestPlugins}, 200);
  EXPECT_EQ(r.exit_code, 130) << r.err;
  EXPECT_NE(r.err.find("interrupted after"), std::string::npos) << r.err;
  EXPECT_NE(r.out.find("frames in"), std::string::npos) << "the statistics are still printed";
}

TEST(Cli, DescribeShowsPortsAndParameters) {
  Result r = rhecs({"describe", "signal.lowpass"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* s : {"Stage signal.lowpass", "in  <double>", "out  <double>", "cutoff_hz  (double)",
                        "default: '5'", "range: [1e-06, 1e+06]", "unit: Hz", "stateful"})
    EXPECT_NE(r.out.find(s), std::string::npos) << s << "\n" << r.out;
  r = rhecs({"describe", "lowpass"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("did you mean: signal.lowpass"), std::string::npos) << r.err;
}

TEST(Cli, StagesVerboseShowsTheLoadReport) {
  Result r = rhecs({"--plugin-path", RHECS_BAD_PLUGIN_DIR, "stages", "-v"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("Plugin search path (in order):\n  " RHECS_BAD_PLUGIN_DIR), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("wrong_abi.so: NOT LOADED"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("! ABI version mismatch"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("+ stage signal.sine"), std::string::npos) << r.out;
  r = rhecs({"--plugin-path", RHECS_BAD_PLUGIN_DIR, "stages"});
  EXPECT_NE(r.err.find("warning: " RHECS_BAD_PLUGIN_DIR "/not_a_plugin.so: not a rhecs plugin"), std::string::npos) << r.err;
}

TEST(Cli, GraphPrintsDotWithPortTypes) {
  Result r = rhecs({"graph", kDefault});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out.rfind("digraph \"signal_filter\"", 0), 0u);
  EXPECT_NE(r.out.find("\"sine\" -> \"noisy\" [label=\"value → in\\ndouble\"]"), std::string::npos) << r.out;
}

TEST(Cli, UsageErrorsExitTwo) {
  EXPECT_EQ(rhecs({}).exit_code, 2);
  EXPECT_EQ(rhecs({"fly"}).exit_code, 2);
  EXPECT_EQ(rhecs({"run"}).exit_code, 2);
  EXPECT_EQ(rhecs({"run", kDefault, "--bogus"}).exit_code, 2);
  EXPECT_EQ(rhecs({"run", "/no/such/file.yaml"}).exit_code, 2);
  for (const char* cmd : {"run", "validate", "stages", "describe", "graph"}) {
    Result r = rhecs({cmd, "--help"});
    EXPECT_EQ(r.exit_code, 0);
    EXPECT_NE(r.out.find(std::string("usage: rhecs ") + cmd), std::string::npos) << cmd;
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
  Result r = rhecs({"batch", (dir / "b.yaml").string(), "--jobs", "2"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("4 runs, 0 failed"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(dir / "out" / "results.csv"));
  EXPECT_TRUE(fs::exists(dir / "out" / "summary.csv"));
  EXPECT_GT(fs::file_size(dir / "out" / "check.rms_error.box.png"), 1000u);
  // Each row is what `rhecs run` gives for that combination on its own.
  Result one = rhecs({"run", kDefault, "--set", "stages.smooth.params.cutoff_hz=8", "--set", "stages.noisy.params.seed=2"});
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
  Result bad = rhecs({"batch", (dir / "bad.yaml").string()});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("bad.yaml:3:5"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("cutof_hz"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(dir / "out_bad" / "results.csv"));
}
