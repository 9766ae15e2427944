#pragma once
// Engine: runs a validated Pipeline on a oneTBB flow graph.
//
//   ticks ─► limiter(max_in_flight) ─► source stage ─► stages … ─► frame_done ─┐
//      ▲          ▲ decrement                                    │
//      └──────────┴──────────────────────────────────────────────┘
// Every stage passes every frame on (empty when it was skipped), so joins on the frame
// sequence number always complete and the limiter is always decremented exactly once per frame.
#include <atomic>
#include <memory>
#include <string>

#include "rhecs/engine/pipeline.hpp"
#include "rhecs/engine/stats.hpp"

namespace rhecs {

enum class RunStatus { Completed, Failed, Interrupted };

struct RunResult {
  RunStatus status = RunStatus::Completed;
  std::string error;  ///< for Failed: "stage 'x' (type) failed on frame N: what()"
  RunStats stats;
};

class Engine {
 public:
  explicit Engine(const Pipeline& pipeline);
  ~Engine();
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;

  /// Creates the resources and stages, runs the graph to the end, then calls safeStop() (on a
  /// failure or interruption) and close() on every stage and resource. `stop_request`, when
  /// given, is polled before each frame (the SIGINT flag): the run then drains and stops.
  RunResult run(const std::atomic<bool>* stop_request = nullptr);

 private:
  struct Impl;
  const Pipeline& pipeline_;
  std::unique_ptr<Impl> impl_;  ///< the last run's stages and graph
};

}  // namespace rhecs
