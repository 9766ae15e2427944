#pragma once
// Connected components of the pixels in an intensity window, found by flood fill from seeds, so
// that the cost follows the component's area and the seeds, not the window's: the tracking
// window of a blob costs its blob. findBlob and BlobTracker share it.
//
// Seeds are looked for on a grid of step `step` (any component with an inscribed disc of radius
// ≥ step/√2 holds a grid point), and each is flood-filled a row span at a time. A stamp image
// marks each component's pixels with its own number; it is kept between calls, so that nothing
// is cleared. The fill counts the component's grey levels (for its median) and its first and
// second moments.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <utility>
#include <vector>

#include "row_spans.hpp"

namespace rhecs::vision {

/// One 8-connected component of the pixels in [lo, hi].
struct FilledComponent {
  cv::Rect box;  ///< image coordinates
  int area_px = 0;
  Eigen::Vector2d centroid_px{0, 0};
  double mu20 = 0, mu02 = 0, mu11 = 0;  ///< central second moments (as cv::Moments' mu of its mask)
  double median_level = 0;              ///< of the segmented pixels' levels
  std::int64_t sum_x = 0, sum_y = 0;    ///< of its pixels' image coordinates, exactly
  cv::Point seed;                       ///< the pixel it was filled from
  std::uint32_t stamp = 0;              ///< its mark in the stamp image
  std::size_t spans_first = 0, spans_end = 0;  ///< its runs in the fill's store (ComponentFill::spans)
  std::uint32_t search = 0;                    ///< the begin() it was filled after
};

class ComponentFill {
 public:
  /// The component of the pixels of `seg` in [lo, hi] that holds (x, y) (image coordinates).
  /// `seg` is what is segmented (the image, or a smoothed copy of it), covering `roi` of an image
  /// of `image_size`; the fill stays within `roi`.
  FilledComponent fill(const cv::Mat& seg, const cv::Rect& roi, cv::Size image_size, int lo, int hi, int x, int y);
  /// Starts a search: the components filled from now on are told apart from each other. Every
  /// fill belongs to a search: call it first.
  void begin(cv::Size image_size);
  /// Whether the pixel of `seg` at (x, y) (image coordinates) is in [lo, hi] and no component
  /// since begin() holds it: a seed for fill.
  bool isSeed(const cv::Mat& seg, const cv::Rect& roi, int lo, int hi, int x, int y) const;
  /// The components of `seg` (as for fill) that the grid of `step` within `roi` meets, each once,
  /// leaving out those filled since begin().
  std::vector<FilledComponent> all(const cv::Mat& seg, const cv::Rect& roi, cv::Size image_size, int lo, int hi, int step);
  /// Whether (x, y) (image coordinates) belongs to `c`, filled since the last begin().
  bool in(const FilledComponent& c, int x, int y) const {
    return x >= 0 && y >= 0 && x < width_ && y < height_ && stamp_[static_cast<std::size_t>(y) * width_ + x] == c.stamp;
  }
  /// The pixels of `c`, filled since the last begin(), as runs of its rows (c.box's rows).
  /// Throws std::logic_error for a component of an earlier search, whose runs are gone.
  RowSpans spans(const FilledComponent& c) const;
  /// The same into `out` (its memory reused).
  void spans(const FilledComponent& c, RowSpans& out) const;

 private:
  void prepare(cv::Size image_size);
  bool filledBefore(std::size_t at) const;

  int width_ = 0, height_ = 0;
  std::vector<std::uint32_t> stamp_;
  std::uint32_t generation_ = 0;
  std::uint32_t first_ = 1;  // the first stamp given out since begin(): the search's are first_ … generation_
  std::vector<std::pair<int, int>> stack_;
  struct RowSpan {
    int y;
    Span span;
  };
  std::vector<RowSpan> spans_;  // every component's runs since begin(), as the fill met them
  std::uint32_t search_ = 0;
  std::array<int, 256> histogram_{};
};

/// The grid step that meets every roughly round component of `min_area_px`: a disc of that area
/// has radius √(A/π) and holds a grid point if the step is ≤ √2 times that.
int gridStepFor(int min_area_px);

/// What the shape test and the learned window read of a component and its surround: the fill of
/// its moment ellipse, the medians of its interior's grey levels (holes filled, eroded by 3×3)
/// and of the ring 3–6 px around it, and that ring's pixel noise.
struct ComponentLevels {
  double fill = 0, level = 0, surround = 0, noise = 0;
};
/// `own`: the component's pixels, within `box` (its bounding box).
ComponentLevels componentLevels(const cv::Mat& grey, const cv::Rect& box, double area_px, double mu20, double mu02, double mu11,
                                const RowSpans& own);

}  // namespace rhecs::vision
