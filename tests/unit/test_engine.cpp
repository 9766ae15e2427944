// Engine semantics, observed from inside the stages (the Probe): order, joins, in-flight
// bounds, failures and safe stops, interruption, the clocks.
#include <array>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <future>
#include <mutex>
#include <random>
#include <thread>
#include <nlohmann/json.hpp>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>
#include <sys/resource.h>
#include <sys/wait.h>

#include "helpers.hpp"
#include "probe.hpp"
#include "rhecs/engine/engine.hpp"
#include "rhecs/engine/interrupt.hpp"
#include "rhecs/engine/output_file.hpp"
#include "rhecs/engine/parallel.hpp"

using rhecs::RunResult;
using rhecs::RunStatus;
using rhecs::test::allErrors;
using rhecs::test::loadText;
using rhecs::test::Probe;

namespace {

/// Runs a pipeline on another thread and fails the test (instead of hanging) after 30 s.
RunResult runWithDeadline(const std::string& yaml, const std::vector<std::string>& overrides = {},
                          const std::atomic<bool>* stop = nullptr, rhecs::EngineOptions options = {}) {
  auto l = loadText(yaml, overrides);
  EXPECT_TRUE(l.ok()) << allErrors(l);
  if (!l.ok()) return {};
  Probe::get().reset();
  rhecs::Engine engine(*l.pipeline, std::move(options));
  auto future = std::async(std::launch::async, [&] { return engine.run(stop); });
  if (future.wait_for(std::chrono::seconds(30)) != std::future_status::ready) {
    ADD_FAILURE() << "the run did not finish within 30 s (deadlock?)";
    std::abort();  // cannot recover a hung graph; abort so the test fails loudly
  }
  return future.get();
}

bool contains(const std::vector<std::string>& v, const std::string& s) {
  return std::find(v.begin(), v.end(), s) != v.end();
}

const rhecs::StageStats& statsOf(const RunResult& r, const std::string& name) {
  for (auto& s : r.stats.stages)
    if (s.name == name) return s;
  throw std::runtime_error("no stage " + name);
}

std::vector<std::uint64_t> iota(std::uint64_t n) {
  std::vector<std::uint64_t> v(n);
  for (std::uint64_t i = 0; i < n; ++i) v[i] = i;
  return v;
}

const char* kScrambleThenSerial = R"(stages:
  src:  { type: test.source }
  mid:  { type: test.delay, in: { in: src.value }, params: { max_delay_us: 400 } }
  sink: { type: test.sink, in: { in: mid.out } }
run: { frames: 300, max_in_flight: 8 }
)";

}  // namespace

TEST(Engine, StatefulStageSeesFramesInOrderBehindAParallelStage) {
  RunResult r = runWithDeadline(kScrambleThenSerial);
  ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
  EXPECT_EQ(Probe::get().order("sink"), iota(300));
  // The premise: the stateless stage really did run frames concurrently and out of order.
  auto mid = Probe::get().order("mid");
  ASSERT_EQ(mid.size(), 300u);
  EXPECT_FALSE(std::is_sorted(mid.begin(), mid.end()));
  EXPECT_GE(Probe::get().maxConcurrent(), 2);
  EXPECT_EQ(r.stats.frames, 300u);
  EXPECT_EQ(statsOf(r, "sink").frames, 300u);
}

TEST(Engine, InFlightNeverExceedsTheLimitAndReachesIt) {
  // The sink holds frame 0 until the limit's worth of frames is in flight (or 5 s pass): the
  // limiter must let exactly that many in, and never more, however long the sink waits.
  const char* held_sink = R"(stages:
  src:  { type: test.source }
  mid:  { type: test.delay, in: { in: src.value }, params: { max_delay_us: 50 } }
  sink: { type: test.sink, in: { in: mid.out }, params: { sleep_us: 100 } }
)";
  for (int limit : {1, 3, 6}) {
    RunResult r = runWithDeadline(held_sink, {"run.max_in_flight=" + std::to_string(limit), "run.frames=60",
                                              "stages.sink.params.hold_first_until_in_flight=" + std::to_string(limit)});
    ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
    EXPECT_EQ(Probe::get().maxInFlight(), limit);
    EXPECT_EQ(Probe::get().order("sink"), iota(60));
  }
}

TEST(Engine, JoinsMatchFramesEvenWhenBranchesReorder) {
  RunResult r = runWithDeadline(R"(stages:
  src:  { type: test.source }
  a:    { type: test.delay, in: { in: src.value }, params: { max_delay_us: 300 } }
  b:    { type: test.delay, in: { in: src.value }, params: { max_delay_us: 50 } }
  add:  { type: test.add, in: { a: a.out, b: b.out } }
  sink: { type: test.sink, in: { in: add.sum, extra: src.value } }
run: { frames: 200, max_in_flight: 8 }
)");
  ASSERT_EQ(r.status, RunStatus::Completed) << r.error;  // test.add throws on a mismatched join
  EXPECT_EQ(Probe::get().order("add").size(), 200u);
  EXPECT_EQ(Probe::get().order("sink"), iota(200));
}

TEST(Engine, AFrameDroppedOnOneBranchIsSkippedDownstreamWithoutStallingTheJoin) {
  RunResult r = runWithDeadline(R"(stages:
  src:  { type: test.source }
  a:    { type: test.delay, in: { in: src.value }, params: { skip_every: 5, max_delay_us: 100 } }
  b:    { type: test.delay, in: { in: src.value } }
  add:  { type: test.add, in: { a: a.out, b: b.out } }
  sink: { type: test.sink, in: { in: add.sum } }
run: { frames: 100, max_in_flight: 4 }
)");
  ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
  EXPECT_EQ(statsOf(r, "add").frames, 80u);
  EXPECT_EQ(statsOf(r, "add").skipped, 20u);
  EXPECT_EQ(statsOf(r, "sink").skipped, 20u);
  auto seen = Probe::get().order("sink");
  ASSERT_EQ(seen.size(), 80u);
  for (auto i : seen) EXPECT_NE(i % 5, 0u);
}

TEST(Engine, OptionalInputIsAbsentWhenNotConnected) {
  RunResult r = runWithDeadline(R"(stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { in: src.value } }
run: { frames: 5 }
)");
  ASSERT_EQ(r.status, RunStatus::Completed);
  for (auto& e : Probe::get().events()) EXPECT_EQ(e.rfind("extra:", 0), std::string::npos);
}

TEST(Engine, SeveralSinksAllSeeEveryFrame) {
  RunResult r = runWithDeadline(R"(stages:
  src:   { type: test.source }
  d:     { type: test.delay, in: { in: src.value }, params: { max_delay_us: 100 } }
  sink1: { type: test.sink, in: { in: src.value } }
  sink2: { type: test.sink, in: { in: d.out } }
run: { frames: 120, max_in_flight: 3 }
)");
  ASSERT_EQ(r.status, RunStatus::Completed);
  EXPECT_EQ(Probe::get().order("sink1"), iota(120));
  EXPECT_EQ(Probe::get().order("sink2"), iota(120));
}

TEST(Engine, SourceEndOfStreamEndsTheRun) {
  RunResult r = runWithDeadline(R"(stages:
  src:  { type: test.source, params: { end_at: 25 } }
  sink: { type: test.sink, in: { in: src.value } }
)");
  ASSERT_EQ(r.status, RunStatus::Completed);
  EXPECT_EQ(r.stats.frames, 25u);
  EXPECT_EQ(Probe::get().order("sink"), iota(25));
}

TEST(Engine, AnyStageCanEndTheRunAfterItsFrame) {
  // A task that is done: its last frame goes on downstream, no new frame starts. With frames in
  // flight, those already admitted finish (at most max_in_flight − 1 more).
  for (int in_flight : {1, 4}) {
    RunResult r = runWithDeadline(R"(stages:
  src:  { type: test.source }
  mid:  { type: test.sink, in: { in: src.value }, params: { end_at: 10 } }
  task: { type: test.delay, in: { in: src.value }, params: { end_at: 10 } }
  after: { type: test.sink, in: { in: task.out } }
run: { frames: 0, max_in_flight: )" + std::to_string(in_flight) + " }\n");
    ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
    const auto seen = Probe::get().order("mid");
    ASSERT_GE(seen.size(), 11u) << in_flight;
    EXPECT_LE(seen.size(), 11u + static_cast<std::size_t>(in_flight - 1)) << in_flight;
    EXPECT_EQ(seen, iota(seen.size())) << in_flight;
    // The ending frame itself still reaches the stages after it.
    const auto after = Probe::get().order("after");
    EXPECT_TRUE(std::find(after.begin(), after.end(), 10u) != after.end()) << in_flight;
  }
}

TEST(Engine, AnExceptionStopsTheRunAndEveryStageAndResourceGetsItsSafeStop) {
  for (int in_flight : {1, 8}) {
    RunResult r = runWithDeadline(R"(resources:
  dev: { type: test.device, params: { label: arm } }
stages:
  src:  { type: test.source }
  mid:  { type: test.delay, in: { in: src.value }, params: { max_delay_us: 100 } }
  sink: { type: test.sink, in: { in: mid.out }, params: { throw_at: 50 } }
  act:  { type: test.actuator, in: { in: src.value }, params: { device: dev } }
run: { frames: 100000 }
)", {"run.max_in_flight=" + std::to_string(in_flight)});
    ASSERT_EQ(r.status, RunStatus::Failed);
    EXPECT_EQ(r.error, "stage 'sink' (test.sink) failed on frame 50: boom at frame 50");
    auto events = Probe::get().events();
    for (auto name : {"src", "mid", "sink", "act", "arm"}) EXPECT_TRUE(contains(events, std::string("safeStop:") + name)) << name;
    for (auto name : {"src", "mid", "sink", "act"}) EXPECT_TRUE(contains(events, std::string("close:") + name)) << name;
    // Stages stop after safeStop, then resources: the device is stopped last.
    EXPECT_EQ(std::find(events.begin(), events.end(), "safeStop:arm") - events.begin(),
              std::find(events.begin(), events.end(), "close:src") - events.begin() - 1);
    EXPECT_LT(r.stats.frames, 50u + 10u) << "the source must stop soon after the failure";
    EXPECT_EQ(Probe::get().order("sink").back(), 50u);
  }
}

TEST(Engine, AnExceptionInAParallelStageIsReportedWithItsFrame) {
  RunResult r = runWithDeadline(R"(stages:
  src:  { type: test.source }
  mid:  { type: test.delay, in: { in: src.value }, params: { throw_at: 17, max_delay_us: 50 } }
  sink: { type: test.sink, in: { in: mid.out } }
run: { frames: 1000, max_in_flight: 8 }
)");
  ASSERT_EQ(r.status, RunStatus::Failed);
  EXPECT_EQ(r.error, "stage 'mid' (test.delay) failed on frame 17: delay failed on purpose");
  auto sink = Probe::get().order("sink");
  EXPECT_TRUE(std::find(sink.begin(), sink.end(), 17u) == sink.end());
}

TEST(Engine, AStageThatFailsToStartStopsEverythingAlreadyStarted) {
  RunResult r = runWithDeadline(R"(resources:
  dev: { type: test.device, params: { label: arm } }
stages:
  src:  { type: test.source }
  bad:  { type: test.fail_start, in: { in: src.value } }
run: { frames: 10 }
)");
  ASSERT_EQ(r.status, RunStatus::Failed);
  EXPECT_EQ(r.error, "stage 'bad' (test.fail_start) failed to start: cannot open device /dev/nothing");
  auto events = Probe::get().events();
  EXPECT_TRUE(contains(events, "safeStop:arm"));
  EXPECT_TRUE(contains(events, "safeStop:src"));
  EXPECT_TRUE(Probe::get().order("src").empty());
}

TEST(Engine, SigintStopsCleanlyWithSafeStops) {
  rhecs::InterruptGuard guard;
  RunResult r = runWithDeadline(R"(resources:
  dev: { type: test.device, params: { label: arm } }
stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { in: src.value }, params: { sigint_at: 30 } }
  act:  { type: test.actuator, in: { in: src.value }, params: { device: dev } }
run: { frames: 0, max_in_flight: 2 }
)", {}, &guard.flag());
  ASSERT_EQ(r.status, RunStatus::Interrupted) << r.error;
  EXPECT_GE(r.stats.frames, 31u);
  EXPECT_LE(r.stats.frames, 34u);
  auto events = Probe::get().events();
  EXPECT_TRUE(contains(events, "safeStop:arm"));
  EXPECT_TRUE(contains(events, "safeStop:act"));
  // frames already in flight were finished, not abandoned
  EXPECT_EQ(Probe::get().order("sink").size(), r.stats.frames);
}

TEST(InterruptGuard, ASignalAfterTheStopFinishedDoesNotKillTheExitingProcess) {
  // A batch stops within 20 ms of a SIGTERM; a second one 20 ms later found the default handler
  // back and killed the process while it printed its results (exit -15, not 143).
  EXPECT_EXIT(
      {
        {
          rhecs::InterruptGuard guard;
          std::raise(SIGTERM);
          if (!guard.interrupted()) std::_Exit(3);
        }
        std::raise(SIGTERM);
        std::_Exit(143);
      },
      testing::ExitedWithCode(143), "");
  // The user who insists still wins: a third signal kills as usual.
  EXPECT_EXIT(
      {
        {
          rhecs::InterruptGuard guard;
          std::raise(SIGTERM);
          std::raise(SIGTERM);
        }
        std::raise(SIGTERM);
        std::_Exit(0);
      },
      testing::KilledBySignal(SIGTERM), "");
}

TEST(Engine, SimulatedClockIsDeterministic) {
  const char* yaml = R"(stages:
  src:  { type: test.source }
  mid:  { type: test.delay, in: { in: src.value }, params: { max_delay_us: 50 } }
  sink: { type: test.sink, in: { in: mid.out } }
run: { frames: 200, max_in_flight: 4, rate_hz: 50 }
)";
  runWithDeadline(yaml);
  auto times1 = Probe::get().times("sink");
  auto order1 = Probe::get().order("sink");
  runWithDeadline(yaml);
  EXPECT_EQ(Probe::get().times("sink"), times1);
  EXPECT_EQ(Probe::get().order("sink"), order1);
  ASSERT_EQ(times1.size(), 200u);
  for (std::size_t i = 0; i < times1.size(); ++i) EXPECT_EQ(times1[i], static_cast<double>(i) / 50.0);
}

TEST(Engine, SignalPipelineGivesBitIdenticalResultsRunToRun) {
  std::string yaml = std::string("stages:\n") +
                     "  sine:   { type: signal.sine }\n"
                     "  noisy:  { type: signal.noise, in: { in: sine.value }, params: { sigma: 0.3 } }\n"
                     "  smooth: { type: signal.lowpass, in: { in: noisy.out } }\n"
                     "  check:  { type: signal.compare, in: { measured: smooth.out, reference: sine.value } }\n"
                     "run: { frames: 500, max_in_flight: 8 }\n";
  RunResult a = runWithDeadline(yaml), b = runWithDeadline(yaml);
  ASSERT_EQ(a.status, RunStatus::Completed);
  EXPECT_EQ(statsOf(a, "check").summary, statsOf(b, "check").summary);
}

TEST(Engine, RealtimeClockPacesFrames) {
  auto t0 = std::chrono::steady_clock::now();
  RunResult r = runWithDeadline(R"(stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { in: src.value } }
run: { frames: 30, clock: realtime, rate_hz: 200 }
)");
  double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(r.status, RunStatus::Completed);
  EXPECT_EQ(r.stats.frames, 30u);
  // On a loaded machine (sanitizers, a parallel build) a tick may find the graph busy and be
  // dropped; that is the clock working. What must hold: no frame is stamped before its tick,
  // and the run lasts at least until the last frame's tick.
  const auto times = Probe::get().times("src");
  const auto order = Probe::get().order("src");
  ASSERT_EQ(times.size(), 30u);
  for (std::size_t i = 0; i < times.size(); ++i) EXPECT_GE(times[i], static_cast<double>(order[i]) / 200.0);
  EXPECT_EQ(order.back() + 1, r.stats.frames + r.stats.dropped_frames);
  EXPECT_GE(wall, static_cast<double>(order.back()) / 200.0);
}

TEST(Engine, AFirstFrameShorterThanAPeriodDoesNotBringTheNextTickForward) {
  // The clock restarts after frame 0 (the warm-up) so that frame 1 is due at once: right for a
  // frame 0 that overran its period, but one that took a millisecond had frame 1 run a
  // millisecond after it, and every later tick a period minus that early (the flake of
  // RealtimeClockPacesFrames: the run ended before its last frame's tick). At 10 Hz a frame
  // 0 far shorter than a period: frame 2 is due 0.2 s after the run began, not ~0.1 s.
  const auto t0 = std::chrono::steady_clock::now();
  RunResult r = runWithDeadline(R"(stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { in: src.value } }
run: { frames: 3, clock: realtime, rate_hz: 10, max_in_flight: 1 }
)");
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(r.status, RunStatus::Completed);
  EXPECT_EQ(r.stats.dropped_frames, 0u);
  EXPECT_GE(wall, 0.2);
  const auto times = Probe::get().times("src");
  ASSERT_EQ(times.size(), 3u);
  EXPECT_LT(times[0], 0.05);  // frame 0 on the clock's first tick
}

TEST(Engine, RealtimeClockDropsFramesWhenTheGraphIsBehind) {
  RunResult r = runWithDeadline(R"(stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { in: src.value }, params: { sleep_us: 12000 } }
run: { frames: 20, clock: realtime, rate_hz: 250, max_in_flight: 1 }
)");
  ASSERT_EQ(r.status, RunStatus::Completed);
  EXPECT_EQ(r.stats.frames, 20u);
  // Each frame takes >= 12 ms, the camera ticks every 4 ms: at least two of every three ticks are lost.
  EXPECT_GE(r.stats.dropped_frames, 2u * 19u);
  auto seen = Probe::get().order("sink");
  ASSERT_EQ(seen.size(), 20u);
  EXPECT_EQ(seen.back() + 1, r.stats.frames + r.stats.dropped_frames);  // frame numbers count the lost ones
}

TEST(Engine, ASlowFirstFrameIsAWarmUpNotFramesDropped) {
  // The first frame of sim_pick_place takes ~85 ms (first render, first allocations): at 60 Hz
  // every realtime run counted its 5 overrun ticks as dropped. The clock now starts after it.
  RunResult r = runWithDeadline(R"(stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { in: src.value }, params: { first_sleep_us: 500000 } }
run: { frames: 5, clock: realtime, rate_hz: 10, max_in_flight: 1 }
)");
  // A tenth of a second a frame, so that only the warm-up (five periods) could drop one, not a
  // loaded machine's hiccup (a 20 ms period was missed once in CI).
  ASSERT_EQ(r.status, RunStatus::Completed);
  EXPECT_EQ(r.stats.frames, 5u);
  EXPECT_EQ(r.stats.dropped_frames, 0u);
  const auto times = Probe::get().times("sink");
  ASSERT_EQ(times.size(), 5u);
  // The clock's time starts with frame 0 at 0 and frame 1 one period later, due at once after
  // frame 0 ended: the warm-up is outside the run's time line.
  for (std::size_t i = 0; i < times.size(); ++i) EXPECT_NEAR(times[i], static_cast<double>(i) / 10.0, 0.05) << i;
}

TEST(Engine, OnTheSourceClockTheSourcePacesTheRunAndFramesCarryTheWallTime) {
  // A camera that blocks 5 ms per frame: the frames follow it, none is dropped, and their times
  // are when the source was asked for them (frame/rate_hz would be 1 ms apart).
  RunResult r = runWithDeadline(R"(stages:
  src:  { type: test.source, params: { spin_us: 5000 } }
  sink: { type: test.sink, in: { in: src.value } }
run: { frames: 20, clock: source, rate_hz: 1000, max_in_flight: 2 }
)");
  ASSERT_EQ(r.status, RunStatus::Completed);
  EXPECT_EQ(r.stats.frames, 20u);
  EXPECT_EQ(r.stats.dropped_frames, 0u);
  const auto times = Probe::get().times("sink");
  ASSERT_EQ(times.size(), 20u);
  EXPECT_GE(times[0], 0.0);
  for (std::size_t i = 1; i < times.size(); ++i) EXPECT_GE(times[i] - times[i - 1], 0.0049) << i;
  EXPECT_LT(times.back(), r.stats.wall_s);
}

TEST(Engine, DISABLED_ARacyStatelessStage) {  // run by TsanSeesARaceInAStage, in a process of its own
  runWithDeadline(R"(stages:
  src:  { type: test.source }
  racy: { type: test.racy, in: { in: src.value } }
  sink: { type: test.sink, in: { in: racy.out } }
run: { frames: 40, max_in_flight: 4 }
)");
}

TEST(Engine, TsanSeesARaceInAStage) {
  // The engine tells ThreadSanitizer the orders oneTBB gives (frame_order.hpp). Told too much, it
  // would hide real races: two frames of a stateless stage that share state must still be one.
#if !defined(__SANITIZE_THREAD__)
  GTEST_SKIP() << "only in a ThreadSanitizer build (-DRHECS_SANITIZE=thread)";
#else
  const char* base = std::getenv("TSAN_OPTIONS");
  const std::string options = std::string(base ? base : "") + ":halt_on_error=1:exitcode=66";
  const std::string log = (std::filesystem::temp_directory_path() / ("rhecs_racy_" + std::to_string(::getpid()) + ".log")).string();
  const std::string command = "TSAN_OPTIONS='" + options + "' /proc/" + std::to_string(::getpid()) +
                              "/exe --gtest_also_run_disabled_tests --gtest_filter=Engine.DISABLED_ARacyStatelessStage > " +
                              log + " 2>&1";
  const int status = std::system(command.c_str());
  std::ifstream in(log);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::filesystem::remove(log);
  ASSERT_TRUE(WIFEXITED(status)) << text;
  EXPECT_EQ(WEXITSTATUS(status), 66) << text;
  EXPECT_NE(text.find("WARNING: ThreadSanitizer: data race"), std::string::npos) << text;
  EXPECT_NE(text.find("rhecs::test::Racy::process"), std::string::npos) << text;
#endif
}

TEST(Engine, StatsCountFramesAndLatency) {
  RunResult r = runWithDeadline(kScrambleThenSerial, {"run.frames=50"});
  ASSERT_EQ(r.status, RunStatus::Completed);
  const auto& mid = statsOf(r, "mid");
  EXPECT_EQ(mid.frames, 50u);
  EXPECT_GT(mid.mean_us, 0.0);
  EXPECT_LE(mid.p50_us, mid.p99_us);
  EXPECT_LE(mid.p99_us, mid.max_us);
  // Busy time is the sum of the latencies: it must equal mean × frames (float samples: 1e-5).
  EXPECT_NEAR(mid.busy_s, mid.mean_us * 1e-6 * static_cast<double>(mid.frames), 1e-5 * mid.busy_s);
  EXPECT_GE(mid.mean_us, 0.3 * 200.0);  // the stage sleeps 0–400 us, 200 us on average: at least that long
  EXPECT_EQ(statsOf(r, "sink").summary.at(0).first, "frames_seen");
  EXPECT_EQ(statsOf(r, "sink").summary.at(0).second, 50.0);
  const auto json = nlohmann::json::parse(r.stats.json());
  ASSERT_EQ(json["stages"].size(), r.stats.stages.size());
  auto stageJson = [&](const std::string& name) {
    for (const auto& st : json["stages"])
      if (st["name"] == name) return st;
    return nlohmann::json();
  };
  const auto mid_json = stageJson("mid");
  EXPECT_EQ(mid_json["name"], "mid");
  EXPECT_EQ(mid_json["type"], "test.delay");
  EXPECT_EQ(mid_json["frames"], 50);
  EXPECT_EQ(mid_json["p99_us"].get<double>(), mid.p99_us);
  EXPECT_EQ(stageJson("sink")["summary"]["frames_seen"], 50.0);
  EXPECT_EQ(json["frames"], 50);
}

TEST(Engine, CommandLatencyRunsFromTheSourcesOutputToTheLastStageThatIsNotASink) {
  // work spins 2 ms and feeds the sink, which sleeps 20 ms: the command is out after work, and
  // neither the source nor the sink is in the figure (the frame latency has the sink's 20 ms).
  RunResult r = runWithDeadline(R"(stages:
  src:  { type: test.source }
  work: { type: test.spin, in: { in: src.value }, params: { spin_us: 2000 } }
  sink: { type: test.sink, in: { in: work.out }, params: { sleep_us: 20000 } }
run: { frames: 10 }
)");
  ASSERT_EQ(r.status, RunStatus::Completed);
  const rhecs::LatencyDistribution& c = r.stats.command_latency;
  EXPECT_EQ(c.count, 10u);
  EXPECT_GE(c.p50_us, 2000.0);
  EXPECT_LT(c.p50_us, 20000.0);
  EXPECT_GE(r.stats.frame_latency_p50_us, 22000.0);
  EXPECT_LE(c.p50_us, c.p99_us);
  EXPECT_LE(c.p99_us, c.max_us);
  std::uint64_t binned = 0;
  for (const rhecs::LatencyBin& b : c.bins) binned += b.count;
  EXPECT_EQ(binned, c.count);
  const auto json = nlohmann::json::parse(r.stats.json());
  EXPECT_EQ(json["command_latency"]["frames"], 10);
  EXPECT_EQ(json["command_latency"]["p99_us"].get<double>(), c.p99_us);
  EXPECT_EQ(json["command_latency"]["bins"].size(), c.bins.size());
  EXPECT_GT(json["peak_rss_mb"].get<double>(), 1.0);
  EXPECT_GT(json["rss_mb"].get<double>(), 1.0);
  EXPECT_LE(json["rss_mb"].get<double>(), json["peak_rss_mb"].get<double>());
}

TEST(Engine, SourceAndSinksOnlyHaveNoCommandLatency) {
  RunResult r = runWithDeadline("stages:\n  src: { type: test.source }\n  sink: { type: test.sink, in: { in: src.value } }\n"
                                "run: { frames: 5 }\n");
  ASSERT_EQ(r.status, RunStatus::Completed);
  EXPECT_EQ(r.stats.command_latency.count, 0u);
  EXPECT_TRUE(std::isnan(r.stats.command_latency.p50_us));
}

// A long run's memory does not grow: the resident set at frame 100 000 against frame 10 000 (by
// then every pool and thread is made). A leak of 12 bytes a frame would be 1 MB.
TEST(Engine, ResidentMemoryDoesNotGrowOverAHundredThousandFrames) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  // ASan holds freed memory in quarantine, TSan keeps shadow and history: the RSS grows there.
  GTEST_SKIP() << "resident memory is the sanitizer's under a sanitizer";
#endif
  std::string yaml = "stages:\n  rss: { type: test.rss, params: { early: 10000, late: 99999 } }\n";
  for (int i = 1; i <= 4; ++i) {  // the last one's output goes nowhere: it is the sink
    // Appended piece by piece: GCC 12 warns, wrongly (-Wrestrict), on "literal" + std::string here.
    yaml.append("  s").append(std::to_string(i)).append(": { type: test.pass, in: { in: ");
    yaml.append(i == 1 ? std::string("rss.value") : std::string("s").append(std::to_string(i - 1)).append(".out"));
    yaml.append(" } }\n");
  }
  yaml += "run: { frames: 100000 }\n";
  RunResult r = runWithDeadline(yaml);
  ASSERT_EQ(r.status, RunStatus::Completed);
  const auto& m = statsOf(r, "rss").summary;
  ASSERT_EQ(m.size(), 2u);
  EXPECT_GT(m[0].second, 1.0);  // read at all
  EXPECT_LT(m[1].second - m[0].second, 1.0) << "MB from frame 10000 (" << m[0].second << ") to 99999 (" << m[1].second << ")";
}

TEST(Latency, BinsAreTenADecadeWithTheCountsOfTheirSamples) {
  rhecs::LatencyHistogram h;
  for (int i = 0; i < 100; ++i) h.add(1.5);  // in [1.26, 1.58): 10^0.1, 10^0.2
  for (int i = 0; i < 7; ++i) h.add(150);   // in [126, 158)
  h.add(0.45);                               // in [0.398, 0.501): 10^-0.4, 10^-0.3
  const std::vector<rhecs::LatencyBin> bins = h.bins(10);
  ASSERT_EQ(bins.size(), 3u);
  EXPECT_DOUBLE_EQ(bins[0].lo_us, 0.398);
  EXPECT_DOUBLE_EQ(bins[0].hi_us, 0.501);
  EXPECT_EQ(bins[0].count, 1u);
  EXPECT_DOUBLE_EQ(bins[1].lo_us, 1.26);
  EXPECT_DOUBLE_EQ(bins[1].hi_us, 1.58);
  EXPECT_EQ(bins[1].count, 100u);
  EXPECT_DOUBLE_EQ(bins[2].lo_us, 126);
  EXPECT_DOUBLE_EQ(bins[2].hi_us, 158);
  EXPECT_EQ(bins[2].count, 7u);
}

TEST(Latency, NeighbouringBinsShareAnEdgeAndEmptyBinsLeaveAGap) {
  rhecs::LatencyHistogram h;
  h.add(1.5), h.add(1.7), h.add(3.5);  // [1.26, 1.58), [1.58, 2.0); [2.0, 3.16) empty; [3.16, 3.98)
  const std::vector<rhecs::LatencyBin> bins = h.bins(10);
  ASSERT_EQ(bins.size(), 3u);
  EXPECT_EQ(bins[0].hi_us, bins[1].lo_us);  // the same number, not merely close
  EXPECT_DOUBLE_EQ(bins[1].hi_us, 2.0);
  EXPECT_DOUBLE_EQ(bins[2].lo_us, 3.16);    // the bins in between had nothing
}

TEST(Engine, StatsJsonHasTheStatusAndNullForWhatIsNotANumber) {
  RunResult r;
  r.status = RunStatus::TaskFailed;
  r.error = "stage 'task' (t), frame 5: \"lost\"\n";
  r.stats.pipeline = "p";
  r.stats.wall_s = NAN;
  r.stats.frames_per_s = INFINITY;
  r.stats.stages.push_back({"s", "test.sink", 3, 0, 1.5, 1, 2, 3, 0.25, {{"k", NAN}, {"j", 0.1}}});
  const auto json = nlohmann::json::parse(rhecs::json(r));
  EXPECT_EQ(json["status"], "task failed");
  EXPECT_EQ(json["error"], r.error);  // quotes and the newline escaped, and read back
  EXPECT_TRUE(json["wall_s"].is_null());
  EXPECT_TRUE(json["frames_per_s"].is_null());
  EXPECT_TRUE(json["stages"][0]["summary"]["k"].is_null());
  EXPECT_EQ(json["stages"][0]["summary"]["j"], 0.1);
  EXPECT_EQ(json["stages"][0]["mean_us"], 1.5);
  const auto ordered = nlohmann::ordered_json::parse(rhecs::json(r));
  std::vector<std::string> keys;
  for (const auto& [key, value] : ordered.items()) keys.push_back(key);
  EXPECT_EQ(keys, (std::vector<std::string>{"pipeline", "status", "error", "frames", "dropped_frames", "wall_s", "run_s",
                                            "frames_per_s", "frame_latency_p50_us", "frame_latency_p99_us", "command_latency",
                                            "peak_rss_mb", "rss_mb", "stages"}));
  EXPECT_EQ(json["command_latency"]["frames"], 0);  // no samples: the figures are null, no bins
  EXPECT_TRUE(json["command_latency"]["p99_us"].is_null());
  EXPECT_TRUE(json["command_latency"]["bins"].empty());
  r.status = RunStatus::Completed, r.error.clear();
  EXPECT_FALSE(nlohmann::json::parse(rhecs::json(r)).contains("error"));
}

TEST(Latency, SummaryInterpolatesBetweenOrderStatistics) {
  rhecs::LatencyHistogram h;
  for (int i = 100; i >= 1; --i) h.add(i);
  auto l = h.summary();
  EXPECT_DOUBLE_EQ(l.mean, 50.5);  // exact
  EXPECT_DOUBLE_EQ(l.max, 100);    // exact
  // 1..100: h = q·99, so p50 is halfway between 50 and 51, p99 is 99 + 0.01·(100 − 99); each
  // order statistic is its 1 % bucket's centre, so within 0.5 %.
  EXPECT_NEAR(l.p50, 50.5, 0.005 * 50.5);
  EXPECT_NEAR(l.p99, 99.01, 0.005 * 99.01);
}

TEST(Latency, AMillionSamplesInFixedMemoryAgreeWithTheExactPercentiles) {
  // Log-normal latencies (median 40 µs, a long tail), against percentile() of the samples.
  std::mt19937_64 rng(7);
  std::lognormal_distribution<double> dist(std::log(40.0), 0.8);
  rhecs::LatencyHistogram h;
  std::vector<double> all;
  for (int i = 0; i < 1000000; ++i) all.push_back(dist(rng)), h.add(all.back());
  EXPECT_EQ(h.count(), 1000000u);
  for (double q : {0.01, 0.5, 0.9, 0.99, 0.999}) {
    const double exact = rhecs::percentile(all, q);
    EXPECT_NEAR(h.quantile(q), exact, 0.005 * exact) << q;
  }
  EXPECT_DOUBLE_EQ(h.quantile(1), *std::max_element(all.begin(), all.end()));
  EXPECT_DOUBLE_EQ(h.quantile(0), *std::min_element(all.begin(), all.end()));
}

// ---- feedback edges ---------------------------------------------------------------------------

TEST(Engine, AFeedbackEdgeCarriesFrameNsOutputIntoFrameNPlusOne) {
  // loop.out = 10 × frame; late passes it on; loop.prev is late.out of the previous frame.
  RunResult r = runWithDeadline(R"(stages:
  src:  { type: test.source }
  loop: { type: test.loopback, in: { in: src.value, prev: late.out@prev } }
  late: { type: test.pass_serial, in: { in: loop.out } }
run: { frames: 6 }
)");
  ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
  std::vector<std::string> got;
  for (const std::string& e : Probe::get().events())
    if (e.rfind("prev:", 0) == 0) got.push_back(e);
  const std::vector<std::string> expected = {"prev:0:none", "prev:1:0", "prev:2:10", "prev:3:20", "prev:4:30", "prev:5:40"};
  EXPECT_EQ(got, expected);
}

TEST(Engine, AFeedbackEdgeFromAStageSkippedLastFrameIsEmpty) {
  // test.delay emits nothing on every third frame (skip_every: 3), so the engine skips `late`
  // (its required input is absent): the frame after gets nothing back, not `late`'s output of
  // two frames before, which is still in the engine's other slot.
  RunResult r = runWithDeadline(R"(stages:
  src:  { type: test.source }
  loop: { type: test.loopback, in: { in: src.value, prev: late.out@prev } }
  gap:  { type: test.delay, in: { in: loop.out }, params: { skip_every: 3 } }
  late: { type: test.pass_serial, in: { in: gap.out } }
run: { frames: 7 }
)");
  EXPECT_EQ(statsOf(r, "late").skipped, 3u);  // frames 0, 3, 6
  ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
  std::vector<std::string> got;
  for (const std::string& e : Probe::get().events())
    if (e.rfind("prev:", 0) == 0) got.push_back(e);
  ASSERT_EQ(got.size(), 7u);
  for (std::size_t n = 1; n < got.size(); ++n) {
    const bool skipped = (n - 1) % 3 == 0;
    EXPECT_EQ(got[n], "prev:" + std::to_string(n) + ":" + (skipped ? std::string("none") : std::to_string(10 * (n - 1)))) << n;
  }
}

// ---- logging -----------------------------------------------------------------------------------

namespace {
struct CapturedLog : rhecs::LogSink {
  std::mutex mutex;
  std::vector<std::string> lines;
  void write(rhecs::LogLevel, std::string_view line) override {
    std::lock_guard lock(mutex);
    lines.emplace_back(line);
  }
};

std::vector<std::string> logOf(rhecs::LogLevel level) {
  auto l = loadText(R"(stages:
  src:  { type: test.source }
  loop: { type: test.loopback, in: { in: src.value, prev: loop.out@prev } }
run: { frames: 3 }
)");
  EXPECT_TRUE(l.ok()) << allErrors(l);
  auto sink = std::make_shared<CapturedLog>();
  rhecs::Engine engine(*l.pipeline, rhecs::EngineOptions{sink, level});
  EXPECT_EQ(engine.run().status, RunStatus::Completed);
  return sink->lines;
}
}  // namespace

TEST(Engine, EveryLogLineCarriesLevelStageAndFrame) {
  const std::vector<std::string> info = {"warn  loop frame 0: nothing fed back", "info  loop frame 1: fed back 0",
                                         "info  loop frame 2: fed back 10"};
  EXPECT_EQ(logOf(rhecs::LogLevel::Info), info);
  EXPECT_EQ(logOf(rhecs::LogLevel::Warn), std::vector<std::string>{info[0]});
  EXPECT_TRUE(logOf(rhecs::LogLevel::Off).empty());
}

TEST(Engine, LogLevelsParseByName) {
  EXPECT_EQ(rhecs::parseLogLevel("debug"), rhecs::LogLevel::Debug);
  EXPECT_EQ(rhecs::parseLogLevel("warn"), rhecs::LogLevel::Warn);
  EXPECT_EQ(rhecs::parseLogLevel("off"), rhecs::LogLevel::Off);
  EXPECT_FALSE(rhecs::parseLogLevel("loud"));
  EXPECT_EQ(rhecs::formatted("%.3f mm at %d", 1.23456, 7), "1.235 mm at 7");
}

TEST(Percentile, LinearBetweenOrderStatistics) {
  using rhecs::percentile;
  // By hand: sorted {1, 2, 4, 10}, h = q·3.
  const std::vector<double> v = {10, 1, 4, 2};
  EXPECT_DOUBLE_EQ(percentile(v, 0), 1);
  EXPECT_DOUBLE_EQ(percentile(v, 1), 10);
  EXPECT_DOUBLE_EQ(percentile(v, 0.5), 3);      // h = 1.5: 2 + 0.5·(4 − 2)
  EXPECT_DOUBLE_EQ(percentile(v, 0.25), 1.75);  // h = 0.75: 1 + 0.75·(2 − 1)
  EXPECT_DOUBLE_EQ(percentile(v, 0.9), 8.2);    // h = 2.7: 4 + 0.7·(10 − 4)
  EXPECT_DOUBLE_EQ(percentile(v, 2), 10);       // q clamped to [0, 1]
  EXPECT_DOUBLE_EQ(percentile({7}, 0.3), 7);
  EXPECT_DOUBLE_EQ(percentile({5, 5, 5, 1}, 0.5), 5);  // ties: h = 1.5 between 5 and 5
  EXPECT_TRUE(std::isnan(percentile({}, 0.5)));
  EXPECT_TRUE(std::isnan(percentile(v, NAN)));
}

TEST(Engine, AStopLetsTheFrameInFlightFinishAndAnAbortCutsItShort) {
  // src → slow (sleeps up to 20 ms) → sink, one frame at a time; the flags are set while frames run.
  const char* yaml = R"(stages:
  src:  { type: test.source }
  slow: { type: test.delay, in: { in: src.value }, params: { max_delay_us: 20000 } }
  sink: { type: test.sink, in: { in: slow.out } }
run: { frames: 0 }
)";
  auto l = loadText(yaml);
  ASSERT_TRUE(l.ok()) << allErrors(l);
  for (const bool abort : {false, true}) {
    std::atomic<bool> stop{false}, cut{false};
    Probe::get().reset();
    rhecs::Engine engine(*l.pipeline);
    std::thread signaller([&] {
      std::this_thread::sleep_for(std::chrono::milliseconds(150));
      stop = true;
      if (abort) cut = true;
    });
    const RunResult r = engine.run(&stop, &cut);
    signaller.join();
    EXPECT_EQ(r.status, RunStatus::Interrupted) << abort;
    const auto src = Probe::get().order("src").size(), sink = Probe::get().order("sink").size();
    ASSERT_GT(src, 2u);
    // A stop drains: every frame that left the source reaches the sink. An abort skips the
    // stages after the one that was running: the last frame never reaches the sink.
    if (abort) EXPECT_EQ(sink + 1, src);
    else EXPECT_EQ(sink, src);
    EXPECT_TRUE(contains(Probe::get().events(), "safeStop:sink")) << abort;
  }
}

// ---- output files ------------------------------------------------------------------------------

TEST(OutputFile, ASecondWriterOfTheSamePathIsRefusedAndAStopLeavesTheOldFileWhole) {
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) / "rhecs_output_file";
  std::filesystem::remove_all(dir);
  const std::string path = (dir / "run.csv").string();
  {
    rhecs::OutputFile first(path);
    first.writeLine("a,b");
    first.writeLine("1,2");
    first.commit();
  }
  auto slurp = [](const std::string& p) {
    std::ifstream in(p);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  EXPECT_EQ(slurp(path), "a,b\n1,2\n");
  {
    rhecs::OutputFile second(path);  // a new run of the same recording
    second.writeLine("a,b");
    try {
      rhecs::OutputFile third(path);  // another run, at the same time
      ADD_FAILURE() << "a second writer of the same path was let in";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("another run is writing '" + path + "'"), std::string::npos) << e.what();
    }
    EXPECT_EQ(slurp(path), "a,b\n1,2\n") << "the refused writer touched nothing";
    // The run stops here (no commit): the committed file is whole, the new rows are in .partial.
  }
  EXPECT_EQ(slurp(path), "a,b\n1,2\n");
  EXPECT_EQ(slurp(path + ".partial"), "a,b\n");
  rhecs::OutputFile again(path);  // the lock went with the stopped writer
  again.writeLine("x");
  again.commit();
  EXPECT_EQ(slurp(path), "x\n");
}

/// The process's CPU time (user + system), s.
double cpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

TEST(Engine, AWakeAheadSpinsTheWorkersBeforeEachTickAndEndsWithTheRun) {
  if (tbb::info::default_concurrency() < 2) GTEST_SKIP() << "one core: no worker to wake";
  // 40 frames at 200 Hz (5 ms apart), the workers woken 2 ms before each tick: they spin at least
  // from then until the pacer's tick, so a run costs some 40 × 2 ms more CPU time than without
  // (at least a quarter of that is asked: beside other busy processes, as under ctest -j2 with a
  // benchmark running, a spinning thread gets part of a core; measured there 30–36 ms a run, and
  // 160 ms on a quiet machine).
  const std::string yaml = R"(stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { in: src.value } }
run: { frames: 40, clock: realtime, rate_hz: 200 }
)";
  // The first run pays for the start (its plugin, oneTBB's threads): not counted. Then two of each.
  double cpu_s[2] = {0, 0};
  for (const int ahead_us : {-1, 0, 2000, 0, 2000}) {
    if (ahead_us < 0) {
      ASSERT_EQ(runWithDeadline(yaml).status, RunStatus::Completed);
      continue;
    }
    const double before = cpuSeconds();
    RunResult r = runWithDeadline(yaml, {"run.wake_ahead_us=" + std::to_string(ahead_us)});
    cpu_s[ahead_us ? 1 : 0] += cpuSeconds() - before;
    ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
    EXPECT_EQ(r.stats.frames, 40u);
    EXPECT_EQ(Probe::get().order("sink").size(), 40u);
  }
  EXPECT_GT(cpu_s[1] - cpu_s[0], 2 * 0.25 * 40 * 0.002) << "without " << cpu_s[0] << " s, with " << cpu_s[1] << " s";
}

TEST(Engine, ARealtimeRunNeedsNoSecondThread) {
  // The realtime clock paces on a thread of its own: with oneTBB allowed one thread (a
  // one-core machine), the frames still run. Pacing inside the graph's input node held that one
  // thread for ever, and this run never ended.
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  RunResult r = runWithDeadline(R"(stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { in: src.value } }
run: { frames: 20, clock: realtime, rate_hz: 200 }
)");
  ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
  EXPECT_EQ(r.stats.frames, 20u);
  EXPECT_EQ(Probe::get().order("sink").size(), 20u);
}

TEST(ForBothViews, RunsBothViewsAndReportsCameraOnesErrorWhicheverEndsFirst) {
  std::array<int, 2> done{};
  rhecs::forBothViews([&](int i) { done[static_cast<std::size_t>(i)] = i + 1; });
  EXPECT_EQ(done, (std::array<int, 2>{1, 2}));
  // Camera 2 throws at once, camera 1 later: camera 1's error, every time.
  for (int k = 0; k < 20; ++k) {
    try {
      rhecs::forBothViews([&](int i) {
        if (i == 0) std::this_thread::sleep_for(std::chrono::milliseconds(2));
        throw std::runtime_error("camera " + std::to_string(i + 1));
      });
      FAIL() << "no error";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "camera 1");
    }
  }
  // Only camera 2 fails: camera 1 still ran to its end, and camera 2's error is the one reported.
  bool camera_1_ended = false;
  try {
    rhecs::forBothViews([&](int i) {
      if (i == 1) throw std::runtime_error("camera 2");
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
      camera_1_ended = true;
    });
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "camera 2");
  }
  EXPECT_TRUE(camera_1_ended);
}

namespace {
/// Records what a RunWatcher is told: the outputs it was offered, and per frame its packets' values.
struct RecordingWatcher : rhecs::RunWatcher {
  std::vector<std::string> offered;  // "stage.port:type", in the order asked
  std::vector<std::string> accepted;
  std::mutex mutex;
  std::map<std::uint64_t, std::map<std::size_t, std::int64_t>> values;  // frame → port → value
  std::vector<std::uint64_t> done;
  std::vector<std::size_t> seen_when_done;  // per frameDone: how many of its ports had been given
  std::vector<std::string> stage_names;
  std::map<std::size_t, std::set<std::uint64_t>> timed;  // stage → the frames it was timed on
  std::atomic<bool> wired_{false};
  void stages(const std::vector<std::string>& names) override { stage_names = names, wired_ = true; }
  bool wired() const { return wired_.load(); }
  void stageTimed(std::size_t stage, std::uint64_t frame, double seconds) override {
    std::lock_guard lock(mutex);
    if (seconds >= 0) timed[stage].insert(frame);
  }
  std::size_t doneCount() {
    std::lock_guard lock(mutex);
    return done.size();
  }
  bool watches(const Port& p) override {
    const std::string name = std::string(p.stage) + "." + std::string(p.port) + ":" + std::string(p.type);
    offered.push_back(name);
    const bool want = p.stage != "b";  // all but the second pass stage
    if (want) accepted.push_back(name);
    return want;
  }
  void output(std::size_t port, std::uint64_t frame, double, const rhecs::Packet& packet) override {
    std::lock_guard lock(mutex);
    values[frame][port] = packet.get<std::int64_t>();
  }
  void frameDone(std::uint64_t frame) override {
    std::lock_guard lock(mutex);
    done.push_back(frame);
    seen_when_done.push_back(values[frame].size());
  }
};
}  // namespace

TEST(Engine, AWatcherIsGivenTheOutputsItAsksForOnEveryFrameAndToldWhenEachFrameIsDone) {
  // Four frames in flight, two stateless stages: the watcher's calls come from several threads.
  const std::string yaml = R"(stages:
  src:  { type: test.source }
  a:    { type: test.pass, in: { in: src.value } }
  b:    { type: test.pass, in: { in: a.out } }
  sink: { type: test.sink, in: { in: b.out } }
run: { frames: 200, max_in_flight: 4 }
)";
  auto watcher = std::make_shared<RecordingWatcher>();
  rhecs::EngineOptions options;
  options.watcher = watcher;
  const RunResult r = runWithDeadline(yaml, {}, nullptr, options);
  ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
  // Asked once for every output of every stage (the sink has none), in the pipeline's order.
  EXPECT_EQ(watcher->offered, (std::vector<std::string>{"src.value:int", "a.out:int", "b.out:int"}));
  EXPECT_EQ(watcher->accepted, (std::vector<std::string>{"src.value:int", "a.out:int"}));
  // Every frame's two accepted outputs, each the frame number the source emitted; b's never.
  ASSERT_EQ(watcher->values.size(), 200u);
  for (const auto& [frame, ports] : watcher->values) {
    EXPECT_EQ(ports.size(), 2u) << "frame " << frame;
    for (const auto& [port, value] : ports) EXPECT_EQ(value, static_cast<std::int64_t>(frame)) << "port " << port;
  }
  // Each frame done once, after both its outputs.
  std::vector<std::uint64_t> done = watcher->done;
  std::sort(done.begin(), done.end());
  for (std::size_t i = 0; i < done.size(); ++i) ASSERT_EQ(done[i], i);
  EXPECT_EQ(done.size(), 200u);
  for (const std::size_t seen : watcher->seen_when_done) EXPECT_EQ(seen, 2u);
  // Every stage timed on every frame, named in the pipeline's order.
  EXPECT_EQ(watcher->stage_names, (std::vector<std::string>{"src", "a", "b", "sink"}));
  ASSERT_EQ(watcher->timed.size(), 4u);
  for (const auto& [stage, frames] : watcher->timed) EXPECT_EQ(frames.size(), 200u) << "stage " << stage;
}

TEST(Engine, AGateHoldsAPausedRunStepsItAFrameAtATimeAndResumesIt) {
  const std::string yaml = R"(stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { in: src.value } }
run: { frames: 40 }
)";
  for (const char* clock : {"simulated", "realtime"}) {
    SCOPED_TRACE(clock);
    auto watcher = std::make_shared<RecordingWatcher>();
    rhecs::EngineOptions options;
    options.watcher = watcher;
    options.gate = std::make_shared<rhecs::FrameGate>();
    options.gate->pause();  // before the first frame
    auto run = std::async(std::launch::async, [&] {
      return runWithDeadline(yaml, {std::string("run.clock=") + clock, "run.rate_hz=200"}, nullptr, options);
    });
    // Polled, not slept: loading the plugins may take a while on a loaded machine.
    auto reaches = [&](std::size_t n) {
      for (int k = 0; k < 1000 && watcher->doneCount() < n; ++k) std::this_thread::sleep_for(std::chrono::milliseconds(10));
      std::this_thread::sleep_for(std::chrono::milliseconds(100));  // and no further
      return watcher->doneCount();
    };
    while (!watcher->wired()) std::this_thread::sleep_for(std::chrono::milliseconds(5));  // the graph is built
    EXPECT_EQ(reaches(0), 0u) << "a paused run started a frame";
    for (int k = 0; k < 3; ++k) options.gate->step();
    EXPECT_EQ(reaches(3), 3u) << "three steps, three frames";
    options.gate->step();
    EXPECT_EQ(reaches(4), 4u);
    options.gate->resume();
    const RunResult r = run.get();
    ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
    EXPECT_EQ(watcher->doneCount(), 40u);
    // Paused three times for 100 ms or more at 200 Hz: counted as late frames, that would be 20
    // or more each. A loaded machine may still miss a 5 ms tick now and then.
    EXPECT_LT(r.stats.dropped_frames, 5u);
  }
}

TEST(Engine, AStopEndsAPausedRun) {
  const std::string yaml = R"(stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { in: src.value } }
run: { frames: 0 }
)";
  rhecs::EngineOptions options;
  options.gate = std::make_shared<rhecs::FrameGate>();
  options.gate->pause();
  std::atomic<bool> stop{false};
  auto run = std::async(std::launch::async, [&] { return runWithDeadline(yaml, {}, &stop, options); });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  stop = true;
  const RunResult r = run.get();
  EXPECT_EQ(r.status, RunStatus::Interrupted);
  EXPECT_EQ(r.stats.frames, 0u);
}
