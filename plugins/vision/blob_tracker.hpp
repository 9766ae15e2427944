#pragma once
// Starting at a chosen blob and following it, as vpDot2 does (initTracking at a clicked point,
// then track): the intensity window is learned from the blob's own grey levels and re-learned on
// every good detection (illumination drift); the position is predicted from the last two frames
// and the component nearest the prediction that passes the shape test is the blob, never simply
// the largest in the window. A blob that fails is reported lost with the reason and searched for
// around its predicted position for a few frames, then in the whole image.
// Framework-free: the vision stages adapt it (feature_tracker.hpp).
#include <optional>
#include <string>

#include "blob.hpp"

namespace rhecs::vision {

/// Where the intensity window comes from.
enum class Level {
  Window,   ///< the hand-set intensity window (BlobRules' intensity_min … intensity_max); learned
            ///< where at the start 3 σ of the noise reaches past its edge from the blob's level
  Otsu,     ///< Otsu's threshold of the search window, each frame (the two modes of its histogram)
  Learned,  ///< from the blob's own grey levels and its surround's, re-learned on each detection
};

/// What a component must be to be the tracked blob.
struct ShapeRules {
  int min_area_px = 10, max_area_px = 5000;  ///< absolute limits
  double area_ratio = 2.0;   ///< and within [last / ratio, last · ratio] of the last accepted area
  double min_fill = 0.6;     ///< its area over that of the ellipse of its second moments (a disc: 1)
  double min_contrast = 20;  ///< grey levels between its median and its surround's median
};

struct BlobTrackerRules {
  Level level = Level::Learned;
  int intensity_min = 200, intensity_max = 255;  ///< Level::Window
  /// Level::Learned: the threshold lies this fraction of the way from the surround's median to
  /// the blob's (0.5: midway, where a blurred rim is half covered); the window reaches as far
  /// beyond the blob's median on the other side.
  double threshold_fraction = 0.5;
  ShapeRules shape;
  int window_px = 24;  ///< half-size of the search window around the prediction, beyond the blob's own radius
  /// Lost: searched for this many frames around its predicted position (the window widened by
  /// 2 px a frame), then in the whole image.
  int search_frames = 10;
  /// Searched only within this rectangle (the stage's region_px); empty: the whole image.
  cv::Rect bounds_px;
  /// The region's centroid, as vpDot2's: on mire-2's unevenly lit dots it agrees with vpDot2 to
  /// 0.04–0.08 px median, where the rim fit (made for round markers) strays up to 2.9 px on the
  /// elongated, blurred ones (tests/unit/test_vision_real.cpp).
  CentreMethod centre = CentreMethod::Region;
  int open_radius_px = 0;
  /// Where the surround's noise σ comes within 3 σ of the threshold from either side (blob or
  /// surround): segmentation on a (2r + 1)² box mean of the image, r as small as keeps 3 σ / (2r + 1)
  /// and at most this (the centre still reads the raw pixels). 0: the raw pixels always.
  int smooth_radius_px = 2;
  /// startSearch: which of the blobs that pass the shape test is the feature.
  Pick pick = Pick::Largest;
};

struct TrackResult {
  bool found = false;
  Blob blob;                ///< when found
  std::string lost_reason;  ///< when not: why (no component, or why the nearest one failed)
  bool reacquired = false;  ///< found after one or more lost frames, by the wider search
};

/// One blob in one camera. A value class: copy it to branch a track.
class BlobTracker {
 public:
  explicit BlobTracker(BlobTrackerRules rules)
      : rules_(std::move(rules)), low_(rules_.intensity_min), high_(rules_.intensity_max) {}

  /// Starts at the blob under (or touching the 3×3 pixels around) `initial_px`: its window
  /// learned from an Otsu split of a local window around it, grown until the blob fits inside.
  TrackResult start(const cv::Mat& grey, const Eigen::Vector2d& initial_px);
  /// Starts from a blob already found with the intensity window [intensity_min, intensity_max]
  /// (e.g. by findBlob's pick rule on the first frame): its window then learned as above.
  TrackResult start(const cv::Mat& grey, const Blob& seed, int intensity_min, int intensity_max);
  /// Starts without a seed, where a seed's start fails (high noise: the window's largest component
  /// is a patch of table noise): of the components of [intensity_min, intensity_max] within `roi`,
  /// segmented on a box mean as far as the image's noise σ needs, each one's blob split from its
  /// surround as at initial_px; those that pass the shape test with their own level in the window,
  /// the pick rule chooses among. Its window then learned as above.
  TrackResult startSearch(const cv::Mat& grey, const cv::Rect& roi, int intensity_min, int intensity_max);
  /// The blob in the next frame. Before a start: not found.
  TrackResult track(const cv::Mat& grey);

  bool started() const { return last_.has_value(); }
  bool lost() const { return lost_frames_ > 0; }
  /// The intensity window in force, [low, high].
  std::pair<int, int> window() const { return {low_, high_}; }
  std::optional<Eigen::Vector2d> predicted() const;

  struct Candidate;  ///< a connected component of the window's pixels (blob_tracker.cpp)

 private:
  TrackResult begin(const cv::Mat& grey, const Eigen::Vector2d& at, double radius_px);
  std::optional<Candidate> splitAt(const cv::Mat& grey, const cv::Rect& roi, const cv::Point& at, std::string& why);
  /// `whole_image`: the search after search_frames lost, whose other components are seeded on
  /// the grid of min_area_px as the first detection's are (else every pixel of the window).
  TrackResult search(const cv::Mat& grey, cv::Rect roi, const Eigen::Vector2d& at, bool check_area, bool whole_image = false);
  /// Why `c` is not the blob, or "" if it is; `described`: its fill and levels are known (else
  /// only its extent and area are tested).
  std::string failure(const Candidate& c, bool check_area, bool described = true) const;
  void learn(const Candidate& c);
  void accept(const Candidate& c, const Blob& blob);

  BlobTrackerRules rules_;
  int low_ = 0, high_ = 255;
  bool bright_ = true;                 // the blob is brighter than its surround
  int smooth_px_ = 0;                  // segment a (2r + 1)² mean of the image (the pixels are noisy)
  bool learned_window_ = false;        // Level::Learned, or a hand-set window the noise overflows
  double level_ = 0, surround_ = 0;    // their medians at the last detection
  std::optional<std::pair<double, double>> seed_levels_;  // the blob's and surround's at the start
  double learned_at_ = 0;              // the blob's level when the window was last learned
  std::optional<Eigen::Vector2d> last_, previous_;
  double last_area_px_ = 0, radius_px_ = 0;
  int lost_frames_ = 0;
};

}  // namespace rhecs::vision
