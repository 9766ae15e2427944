#pragma once
// RunWatcher: a run seen from outside its graph (the live view, a test). Before the first frame
// it says which stage outputs it wants, by stage, port and type; then it is given each of their
// packets as the stage returns them, and told when each frame has left the graph.
//
// It is called on the stages' threads, for different stages at once, while they wait: it must be
// thread-safe and return at once. A packet is a shared pointer to a value that never changes, so
// keeping it costs nothing; the work on it (encoding an image, a network send) belongs on the
// watcher's own thread, which drops what it has no time for: frames are lost to the watcher,
// never to the graph.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "rhecs/engine/packet.hpp"

namespace rhecs {

class RunWatcher {
 public:
  struct Port {
    std::string_view stage, port, type;  ///< valid during watches() only
  };
  virtual ~RunWatcher() = default;
  /// Once, before watches(): the stages' names, in the pipeline's order (stageTimed()'s `stage`).
  virtual void stages(const std::vector<std::string>& names) { (void)names; }
  /// Once per output of every stage, before the first frame: whether to be given its packets.
  /// Those accepted are numbered 0, 1, … in the order accepted: output()'s `port`.
  virtual bool watches(const Port& port) = 0;
  /// Accepted output `port` gave `packet` (never empty) on the source's frame `frame_index`.
  virtual void output(std::size_t port, std::uint64_t frame_index, double time_s, const Packet& packet) = 0;
  /// Frame `frame_index` has left every stage (after all its output() calls).
  virtual void frameDone(std::uint64_t frame_index) = 0;
  /// Stage `stage` spent `seconds` in its process() on frame `frame_index` (frames it ran on only).
  virtual void stageTimed(std::size_t stage, std::uint64_t frame_index, double seconds) {
    (void)stage, (void)frame_index, (void)seconds;
  }
};

}  // namespace rhecs
