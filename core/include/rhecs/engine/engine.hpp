#pragma once
// Engine: runs a validated Pipeline on a oneTBB flow graph.
//
//   clock (max_in_flight frames admitted) ─► source stage ─► stages … ─► frame_done ─┐
//      ▲                                                                            │
//      └──────────────── a frame has left: the next one is admitted ──────────────┘
// Every stage passes every frame on (empty when it was skipped), so joins on the frame
// sequence number always complete and every frame leaves exactly once.
#include <atomic>
#include <memory>
#include <string>
#include <string_view>

#include "rhecs/engine/frame_gate.hpp"
#include "rhecs/engine/log.hpp"
#include "rhecs/engine/pipeline.hpp"
#include "rhecs/engine/stats.hpp"
#include "rhecs/engine/watch.hpp"

namespace rhecs {

/// How a run ended. Completed: it did what it was asked. TaskFailed: a stage reported that the
/// run's task failed (Frame::failTask, TaskFailure). Failed: a stage, a resource or the engine
/// failed. Interrupted: a stop was requested (Ctrl-C).
enum class RunStatus { Completed, TaskFailed, Failed, Interrupted };
std::string_view toString(RunStatus status);  ///< "completed", "task failed", "failed", "interrupted"

struct RunResult {
  RunStatus status = RunStatus::Completed;
  /// TaskFailed: "stage 'task' (control.pick_place), frame N: the reason"; Failed: "stage 'x'
  /// (type) failed on frame N: what()"; empty otherwise.
  std::string error;
  RunStats stats;
};

struct EngineOptions {
  EngineOptions() = default;
  EngineOptions(std::shared_ptr<LogSink> sink, LogLevel level) : log_sink(std::move(sink)), log_level(level) {}
  /// Where the stages' and the engine's lines go; null: standard error.
  std::shared_ptr<LogSink> log_sink;
  LogLevel log_level = LogLevel::Info;
  /// Given the outputs it asks for, as stages return them (watch.hpp); null: none.
  std::shared_ptr<RunWatcher> watcher;
  /// Asked before each frame is admitted: pause, step, resume (frame_gate.hpp); null: never paused.
  std::shared_ptr<FrameGate> gate;
};

class Engine {
 public:
  explicit Engine(const Pipeline& pipeline, EngineOptions options = {});
  ~Engine();
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;

  /// Creates the resources and stages, runs the graph to the end, then calls safeStop() (on a
  /// failure or interruption) and close() on every stage and resource. `stop_request`, when
  /// given, is polled before each frame (the first signal): the run then drains and stops.
  /// `abort_request` (the second signal) cuts the frames in flight short: no stage starts on
  /// them once it is set. Either ends the run Interrupted.
  RunResult run(const std::atomic<bool>* stop_request = nullptr, const std::atomic<bool>* abort_request = nullptr);

 private:
  struct Impl;
  const Pipeline& pipeline_;
  EngineOptions options_;
  std::unique_ptr<Impl> impl_;  ///< the last run's stages and graph
};

}  // namespace rhecs
