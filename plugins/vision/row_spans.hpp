#pragma once
// A set of pixels as the runs of its rows, and the morphology the blob measurements need on it.
//
// Why runs: a tracked blob's shape test and centre read its dilations, its erosion and its
// holes, each a whole mask of its box when done pixel by pixel (the place pad's box is 37 × 37
// with its ring, for 568 pixels of pad). On runs each of them costs a few runs a row, and
// the pixels are read once, where a histogram or a moment needs their grey level.
#include <cstddef>
#include <opencv2/core.hpp>
#include <span>
#include <vector>

namespace rhecs::vision {

/// Pixels a … b of a row (image x, both included).
struct Span {
  int a = 0, b = 0;
  int size() const { return b - a + 1; }
};

/// Rows top … top + rows() − 1, each a list of spans left to right that neither overlap nor touch.
class RowSpans {
 public:
  explicit RowSpans(int top = 0) : top_(top) {}
  /// Empty, its rows to start at `top`; keeps its memory (a scratch set reused frame after frame).
  void clear(int top) { top_ = top, start_.clear(), spans_.clear(); }

  /// Appends [a, b] to row y: rows in ascending order (y ≥ the last row added, rows between
  /// left empty), a row's spans from left to right, not touching the one before.
  void add(int y, int a, int b);
  /// Extends the rows to y (inclusive), empty.
  void reach(int y);
  /// The set of `box`'s pixels for which own(x, y) (image coordinates) is true: box.height rows.
  template <class Own>
  static RowSpans of(const cv::Rect& box, Own&& own);
  /// The same into this set (its memory reused).
  template <class Own>
  void into(const cv::Rect& box, Own&& own);

  int top() const { return top_; }
  int rows() const { return start_.empty() ? 0 : static_cast<int>(start_.size()) - 1; }
  /// Row y's spans (none outside the rows).
  std::span<const Span> row(int y) const {
    const int r = y - top_;
    if (r < 0 || r >= rows()) return {};
    return {spans_.data() + start_[static_cast<std::size_t>(r)], spans_.data() + start_[static_cast<std::size_t>(r) + 1]};
  }
  bool contains(int x, int y) const {
    for (const Span& s : row(y))
      if (x <= s.b) return x >= s.a;
    return false;
  }
  int count() const;

 private:
  int top_ = 0;
  std::vector<std::size_t> start_;  // row r is spans_[start_[r], start_[r + 1])
  std::vector<Span> spans_;
};

/// The dilation of `s` by a symmetric structuring element of 2r + 1 rows, row dy (−r … r) being
/// half_widths[dy + r] pixels either side of its centre, as cv::dilate gives it with nothing
/// beyond `clip` (its result is within `clip`).
RowSpans dilated(const RowSpans& s, std::span<const int> half_widths, const cv::Rect& clip);
/// The same into `out` (its memory reused; not `s` itself).
void dilate(const RowSpans& s, std::span<const int> half_widths, const cv::Rect& clip, RowSpans& out);

/// The 3×3 erosion of `s`, as cv::erode gives it where pixels outside the set are 0, except
/// that, where `frame` is not empty, the pixels beyond `frame` count as in the set (the border
/// cv::erode gives an image's edge).
RowSpans eroded3x3(const RowSpans& s, const cv::Rect& frame = {});
/// The same into `out` (its memory reused; not `s` itself).
void erode3x3(const RowSpans& s, const cv::Rect& frame, RowSpans& out);

/// `s` with its holes filled: every pixel of `box` that no 4-connected path of pixels of `box`
/// outside `s` joins to the box's edge (the background of an 8-connected shape), as the shape's
/// outer contour drawn filled.
RowSpans holesFilled(const RowSpans& s, const cv::Rect& box);
/// The same into `out` (its memory reused; not `s` itself).
void fillHoles(const RowSpans& s, const cv::Rect& box, RowSpans& out);

template <class Own>
RowSpans RowSpans::of(const cv::Rect& box, Own&& own) {
  RowSpans out(box.y);
  out.into(box, own);
  return out;
}

template <class Own>
void RowSpans::into(const cv::Rect& box, Own&& own) {
  RowSpans& out = *this;
  out.clear(box.y);
  for (int y = box.y; y < box.y + box.height; ++y) {
    out.reach(y);
    for (int x = box.x; x < box.x + box.width; ++x) {
      if (!own(x, y)) continue;
      int b = x;
      while (b + 1 < box.x + box.width && own(b + 1, y)) ++b;
      out.add(y, x, b);
      x = b + 1;  // not in the set
    }
  }
}

}  // namespace rhecs::vision
