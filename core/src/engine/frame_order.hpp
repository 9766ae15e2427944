#pragma once
// What oneTBB orders, told to ThreadSanitizer. oneTBB's scheduler lives in libtbb.so, which Debian
// builds without TSan: the happens-before a task spawn gives (stage A's frame n before stage B's
// frame n, one serial stage's frame n before its n + 1, a task object's memory reused by another
// thread) is invisible to it, and every packet a stage hands on would be reported as a race. The
// engine states these orders here, so that what TSan still reports is a real race: two stages,
// or two frames of a stateless stage, that may run at once touching the same memory.
// Outside a TSan build every call is empty.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "rhecs/engine/happens_before.hpp"

namespace rhecs {

/// A base of the message the graph carries: each copy of it is handed from the thread that made
/// it to the one that reads it (`publish` after writing, `take` before reading), and the memory
/// oneTBB reuses for a later message is handed on from the last owner to the next.
class Handover {
 public:
  Handover() { take(); }
  Handover(const Handover& from) { take(), from.take(); }
  Handover& operator=(const Handover& from) { return take(), from.take(), *this; }
  ~Handover() { publish(); }
  void publish() const { happensBefore(this); }
  void take() const { happensAfter(this); }
};

/// The order of a serial node's calls, and of the run's end. (Its start needs nothing here: the
/// caller's thread hands the first frames to the source node itself, as messages.)
class FrameOrder {
 public:
  /// Nodes 0..nodes-1: the stages, then the clock and the frame-done node.
  void init(std::size_t nodes) { tokens_.assign(nodes, 0); }
  /// A serial node's calls, one after another: `enter` first and `leave` last in each.
  void enter(std::size_t node) const { happensAfter(&tokens_[node]); }
  void leave(std::size_t node) const { happensBefore(&tokens_[node]); }
  /// A frame has left the graph; the caller's thread after the graph ended.
  void frameDone() const { happensBefore(&end_); }
  void afterRun() const {
    happensAfter(&end_);
    for (const std::uint64_t& node : tokens_) happensAfter(&node);  // the clock's last call makes no frame
  }

 private:
  std::vector<std::uint64_t> tokens_;
  std::uint64_t end_ = 0;
};

}  // namespace rhecs
