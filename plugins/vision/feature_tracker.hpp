#pragma once
// The shared body of the blob detector stages (vision.threshold, vision.colour_segment): one
// named feature in both views, started at initial_px or at the component the pick rule chooses,
// then tracked. Grey images: by a BlobTracker per camera (learned window, prediction, shape test,
// lost and found). Colour: by the detector's own `find` in a window around the predicted position,
// the component under it first.
#include <array>
#include <functional>
#include <optional>
#include <string>

#include "blob.hpp"
#include "blob_tracker.hpp"

namespace rhecs::vision {

/// The BlobTrackerRules of a stage declared with declareBlobParams (the level and window set by the stage).
inline BlobTrackerRules blobTrackerRules(const Config& c) {
  BlobTrackerRules r;
  const ComponentRules comp = componentRules(c);
  r.shape.min_area_px = comp.min_area_px, r.shape.max_area_px = comp.max_area_px;
  r.shape.area_ratio = c.param<double>("area_ratio");
  r.shape.min_fill = c.param<double>("min_fill");
  r.shape.min_contrast = c.param<double>("min_contrast");
  r.window_px = c.param<int>("window_px");
  r.centre = comp.centre;
  r.pick = comp.pick;
  r.open_radius_px = comp.open_radius_px;
  return r;
}

class FeatureTracker {
 public:
  /// `find(image, roi, near)`: the detector's blob in `roi` (the component under `near` first).
  /// `window`: the intensity window `find` uses (grey; a seed's window for the BlobTracker).
  using Find = std::function<std::optional<Blob>(const cv::Mat&, const cv::Rect&, const std::optional<Eigen::Vector2d>&)>;

  FeatureTracker(const Config& c, std::string stage_type, int channels,
                 std::optional<BlobTrackerRules> grey_rules = std::nullopt, std::function<std::pair<int, int>()> window = {});

  /// Reads the frame's images, finds the feature in both and writes it to the frame's features.
  void detect(Frame& f, const Find& find);

 private:
  /// Camera i's view; what is worth logging goes to `notes` (the two views run at once).
  void updateGrey(int i, const cv::Mat& view, const Find& find, StereoPoint& p, std::vector<std::string>& notes);
  void updateColour(int i, const cv::Mat& view, const Find& find, StereoPoint& p);
  cv::Rect searched(int i, const cv::Mat& view) const {
    return region_[i] ? *region_[i] & cv::Rect(0, 0, view.cols, view.rows) : cv::Rect(0, 0, view.cols, view.rows);
  }

  std::string name_, stage_type_;
  int channels_;
  bool tracking_;
  int window_;
  std::optional<cv::Rect> region_[2];  // none: the whole image
  std::optional<Eigen::Vector2d> initial_[2];
  std::optional<BlobTrackerRules> grey_rules_;
  std::function<std::pair<int, int>()> window_of_find_;
  std::optional<BlobTracker> blob_[2];
  bool was_lost_[2] = {false, false};
  std::optional<Eigen::Vector2d> last_[2], previous_[2];  // colour tracking
  bool found_once_[2] = {false, false};
};

}  // namespace rhecs::vision
