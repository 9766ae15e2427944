#pragma once
// FrameGate: pause, single step and resume a run from outside it (the live view's controls).
//
// The engine's clock asks it before admitting each frame; while paused, the clock waits (the
// frames in flight finish, no new one starts) until resumed, stepped or the run is stopped. A
// paused realtime run drops no frames: its ticks count again from the resume. A simulated run's
// time stands still while paused; a run paced by its source (a camera) sees the time pass.
#include <atomic>
#include <cstdint>

namespace rhecs {

class FrameGate {
 public:
  void pause() { paused_.store(true); }
  void resume() { steps_.store(0), paused_.store(false); }
  /// While paused: one more frame may start (pressed n times, n frames).
  void step() { steps_.fetch_add(1); }
  bool paused() const { return paused_.load(); }
  /// The clock's question: may the next frame start now? Takes a step when paused.
  bool admit() {
    if (!paused_.load()) return true;
    for (std::int64_t s = steps_.load(); s > 0;)
      if (steps_.compare_exchange_weak(s, s - 1)) return true;
    return false;
  }

 private:
  std::atomic<bool> paused_{false};
  std::atomic<std::int64_t> steps_{0};
};

}  // namespace rhecs
