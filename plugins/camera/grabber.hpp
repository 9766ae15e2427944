#pragma once
// Grabbing one or two sources together on a thread of their own, so that a camera is read at
// its own pace and the graph takes frames when it is ready: every frame in order (a file, the
// simulated clock), or always the newest (a live camera on the realtime clock: a camera that runs
// ahead never fills a queue, and what it skipped is counted). Framework-free.
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "frame_source.hpp"

namespace rhecs::camera {

enum class Delivery {
  Every,   ///< every frame set, in order: the grab thread reads at most two ahead
  Newest,  ///< the newest frame set; those the graph did not take in time are skipped
};

struct GrabberOptions {
  Delivery delivery = Delivery::Every;
  double timeout_s = 3;             ///< longest wait for a frame set before the source counts as stalled
  double pair_tolerance_s = 0.005;  ///< two views pair when their stamps differ by at most this
  bool split_side_by_side = false;  ///< one source whose frames hold both views, left half first
  /// Newest delivery of a file: read it at the pace of its own time stamps (as a camera would
  /// deliver it), not as fast as it decodes.
  bool pace_files = true;
};

struct GrabberCounts {
  std::uint64_t delivered = 0;    ///< frame sets next() returned
  std::uint64_t skipped = 0;      ///< frame sets replaced by a newer one before next() took them
  std::uint64_t unpaired[2] = {};  ///< frames of each view dropped for want of a partner within the tolerance
};

/// Frames of two views pair when their stamps differ by at most the tolerance; otherwise the
/// older is dropped and its source read again. Which of the two to drop, or none (pure).
enum class PairStep { Pair, DropFirst, DropSecond };
PairStep pairStep(double first_stamp_s, double second_stamp_s, double tolerance_s);

class Grabber {
 public:
  /// One source (a mono camera, or a side-by-side stereo stream with split_side_by_side) or two.
  Grabber(std::vector<std::unique_ptr<FrameSource>> sources, GrabberOptions options);
  ~Grabber();
  Grabber(const Grabber&) = delete;
  Grabber& operator=(const Grabber&) = delete;

  /// The next frame set (one image per view), nullopt at the end of a file or sequence. Throws
  /// SourceError(Stalled) when none came for timeout_s, or the error that ended the grab thread.
  std::optional<std::vector<Image>> next();
  GrabberCounts counts() const;
  /// The sources' names, "V4L2 '/dev/video0' + V4L2 '/dev/video2'".
  std::string names() const;

 private:
  struct State;
  std::shared_ptr<State> state_;  // shared with the grab thread, which may outlive a hung driver
};

}  // namespace rhecs::camera
