#pragma once
// ViewWatcher: what the live view shows of a run, gathered as a RunWatcher (watch.hpp) from the
// ports that carry it, chosen by their types, so that it works for any pipeline:
//   stereo_images, image      the camera views (every such port; the page picks one)
//   features.pixels           the features, by name (the first port to give a name wins)
//   truth.ground_truth        where the simulator says they are, and the true error
//   target                    the task's phase and goal
//   control_status            the controller's image error and the goal it aims at
//   double                    any other figure, plotted by its stage and port
// It keeps the newest finished frame (packets are shared, nothing is copied), the figures over
// time, and each stage's process() times. The stages' threads only store and return; the web
// server's threads read it.
#include <Eigen/Core>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "rhecs/domain/types.hpp"
#include "rhecs/engine/stats.hpp"
#include "rhecs/engine/watch.hpp"

namespace rhecs::app::view {

/// A feature as the overlay draws it: its pixels in camera 1 and camera 2.
struct Mark {
  std::string name;
  Eigen::Vector2d at_px[2] = {Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};
  bool valid[2] = {false, false};
};

/// One finished frame, as far as the view watches it.
struct FrameView {
  std::uint64_t index = 0;
  double time_s = 0;
  std::vector<Packet> images;  ///< per image port (imagePorts()), empty where it gave none
  std::vector<Mark> features;  ///< detected, distorted pixels
  std::vector<Mark> truth;     ///< the simulator's true pixels (visible ones valid)
  std::optional<Target> target;
  std::optional<ControlStatus> status;
};

struct SeriesPoint {
  std::uint64_t frame = 0;
  double time_s = 0, value = 0;
};
/// A figure over time: "image error" (px, the controller's), "true error" (mm: the truth's tip
/// from the target's true goal), or a `double` port's values ("stage.port").
struct Series {
  std::string name, unit;
  std::deque<SeriesPoint> points;  ///< in frame order, the newest `capacity` frames
};

/// A stage's process() times over the run so far.
struct StageTimes {
  std::string name;
  std::uint64_t frames = 0;
  double last_us = 0;
  LatencySummary us;
};

class ViewWatcher final : public RunWatcher {
 public:
  /// `tip_feature`: the truth's feature the true error is measured from (control stages' default).
  explicit ViewWatcher(std::string tip_feature = "fingertip", std::size_t series_capacity = 20000);

  void stages(const std::vector<std::string>& names) override;
  bool watches(const Port& port) override;
  void output(std::size_t port, std::uint64_t frame_index, double time_s, const Packet& packet) override;
  void frameDone(std::uint64_t frame_index) override;
  void stageTimed(std::size_t stage, std::uint64_t frame_index, double seconds) override;

  /// "stage.port" of every image port, in the pipeline's order (fixed once the run has started).
  std::vector<std::string> imagePorts() const;
  /// The newest finished frame (null before the first).
  std::shared_ptr<const FrameView> latest() const;
  /// The newest finished frame once it is newer than `after`, or when `timeout` has passed.
  std::shared_ptr<const FrameView> waitNewer(std::optional<std::uint64_t> after, std::chrono::milliseconds timeout) const;
  /// Every series, with the points of frames after `after` only (all: none), the newest `limit`.
  std::vector<Series> seriesAfter(std::optional<std::uint64_t> after, std::size_t limit) const;
  std::vector<StageTimes> stageTimes() const;
  std::uint64_t framesDone() const;

 private:
  enum class Kind { Images, Features, Truth, Target, Status, Value };
  struct Watched {
    Kind kind;
    std::size_t slot;  // Images: its place in images; Value: its series
  };
  void addToSeries(std::size_t series, const SeriesPoint& p);

  std::string tip_feature_;
  std::size_t capacity_;
  std::vector<Watched> watched_;  // by the engine's port number
  std::vector<std::string> image_ports_;
  std::size_t image_error_ = 0, true_error_ = 1;  // their series

  mutable std::mutex mutex_;
  mutable std::condition_variable newer_;
  struct Pending {
    FrameView frame;
    Packet truth;
    std::vector<std::pair<std::size_t, double>> values;  // (series, value)
  };
  std::map<std::uint64_t, Pending> pending_;  // frames in flight
  std::shared_ptr<const FrameView> latest_;
  std::vector<Series> series_;
  struct StageClock {
    std::string name;
    std::uint64_t frames = 0;
    double last_us = 0;
    LatencyHistogram us;
  };
  std::vector<StageClock> stages_;
  std::uint64_t frames_done_ = 0;
};

}  // namespace rhecs::app::view
