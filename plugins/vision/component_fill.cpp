#include "component_fill.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <opencv2/imgproc.hpp>

namespace rhecs::vision {

namespace {

/// Σ i for i in [0, k] and Σ i², exactly.
inline std::int64_t sum1(std::int64_t k) { return k * (k + 1) / 2; }
inline std::int64_t sum2(std::int64_t k) { return k * (k + 1) * (2 * k + 1) / 6; }

/// The half-widths of the rows of OpenCV's 7×7 elliptic structuring element (dy = −3 … 3), the
/// ring's inner edge: taken from OpenCV so that the ring is the one cv::dilate gave.
const std::array<int, 7>& ellipseHalfWidths() {
  static const std::array<int, 7> w = [] {
    const cv::Mat k = cv::getStructuringElement(cv::MORPH_ELLIPSE, {7, 7});
    std::array<int, 7> out{};
    for (int r = 0; r < 7; ++r) out[static_cast<std::size_t>(r)] = (cv::countNonZero(k.row(r)) - 1) / 2;
    return out;
  }();
  return w;
}

/// The median of the values counted in `h` (n of them): the (n / 2)-th smallest, as
/// std::nth_element at n / 2 gives it; 0 for none.
double medianOfHistogram(const std::array<int, 256>& h, int n) {
  if (n <= 0) return 0;
  int below = 0;
  for (int v = 0; v < 256; ++v)
    if ((below += h[static_cast<std::size_t>(v)]) > n / 2) return v;
  return 255;
}

}  // namespace

int gridStepFor(int min_area_px) {
  return std::max(1, static_cast<int>(std::floor(std::sqrt(2.0 * min_area_px / std::numbers::pi))));
}

void ComponentFill::prepare(cv::Size image_size) {
  if (image_size.width != width_ || image_size.height != height_) {
    width_ = image_size.width, height_ = image_size.height;
    stamp_.assign(static_cast<std::size_t>(width_) * height_, 0), generation_ = 0;
  }
}

bool ComponentFill::filledBefore(std::size_t at) const { return stamp_[at] >= first_ && stamp_[at] <= generation_; }

FilledComponent ComponentFill::fill(const cv::Mat& seg, const cv::Rect& roi, cv::Size image_size, int lo, int hi, int x, int y) {
  prepare(image_size);
  ++generation_;  // begin() left room for a fill per pixel: it cannot wrap round within a search
  std::fill(histogram_.begin() + lo, histogram_.begin() + hi + 1, 0);
  const int left = roi.x, right = roi.x + roi.width - 1;
  auto row = [&](int image_y) { return seg.ptr<std::uint8_t>(image_y - roi.y); };  // indexed by image x − roi.x
  auto inRange = [&](const std::uint8_t* r, int at) { return r[at - roi.x] >= lo && r[at - roi.x] <= hi; };
  int x0 = x, x1 = x, y0 = y, y1 = y;
  const std::size_t spans_first = spans_.size();
  std::int64_t n = 0, sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
  stack_.assign(1, {x, y});
  while (!stack_.empty()) {
    const auto [px, py] = stack_.back();
    stack_.pop_back();
    std::uint32_t* stamps = &stamp_[static_cast<std::size_t>(py) * width_];
    if (stamps[px] == generation_) continue;  // reached by another span since it was pushed
    const std::uint8_t* r = row(py);
    int a = px, b = px;  // the span of the row through (px, py)
    while (a > left && inRange(r, a - 1)) --a;
    while (b < right && inRange(r, b + 1)) ++b;
    for (int i = a; i <= b; ++i) stamps[i] = generation_, ++histogram_[r[i - roi.x]];
    spans_.push_back({py, {a, b}});
    const std::int64_t len = b - a + 1, span_x = sum1(b) - sum1(a - 1);
    n += len, sx += span_x, sy += len * py, sxx += sum2(b) - sum2(a - 1), syy += len * py * py, sxy += span_x * py;
    x0 = std::min(x0, a), x1 = std::max(x1, b), y0 = std::min(y0, py), y1 = std::max(y1, py);
    // One seed for each run of the rows above and below that touches the span (8-connected:
    // one pixel beyond each end). A run is stamped whole or not at all.
    for (const int ny : {py - 1, py + 1}) {
      if (ny < roi.y || ny >= roi.y + roi.height) continue;
      const std::uint8_t* next = row(ny);
      const std::uint32_t* next_stamps = &stamp_[static_cast<std::size_t>(ny) * width_];
      for (int i = std::max(a - 1, left); i <= std::min(b + 1, right); ++i) {
        if (!inRange(next, i)) continue;
        if (next_stamps[i] != generation_) stack_.push_back({i, ny});
        while (i + 1 <= std::min(b + 1, right) && inRange(next, i + 1)) ++i;
      }
    }
  }
  FilledComponent c;
  c.box = cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
  c.area_px = static_cast<int>(n);
  const double m = static_cast<double>(n);
  c.centroid_px = {static_cast<double>(sx) / m, static_cast<double>(sy) / m};
  c.mu20 = static_cast<double>(sxx) - static_cast<double>(sx) * static_cast<double>(sx) / m;
  c.mu02 = static_cast<double>(syy) - static_cast<double>(sy) * static_cast<double>(sy) / m;
  c.mu11 = static_cast<double>(sxy) - static_cast<double>(sx) * static_cast<double>(sy) / m;
  int below = 0;
  c.median_level = hi;
  for (int v = lo; v <= hi; ++v)
    if ((below += histogram_[static_cast<std::size_t>(v)]) * 2 > c.area_px) {
      c.median_level = v;
      break;
    }
  c.sum_x = sx, c.sum_y = sy;
  c.seed = {x, y};
  c.stamp = generation_;
  c.spans_first = spans_first, c.spans_end = spans_.size(), c.search = search_;
  return c;
}

RowSpans ComponentFill::spans(const FilledComponent& c) const {
  RowSpans out;
  spans(c, out);
  return out;
}

void ComponentFill::spans(const FilledComponent& c, RowSpans& out) const {
  if (c.search != search_ || c.spans_end > spans_.size())
    throw std::logic_error("ComponentFill::spans: the component was filled before the last begin(), its runs are gone");
  // In raster order (the fill met them in its stack's order); sorted only where asked for.
  thread_local std::vector<RowSpan> sorted;
  sorted.assign(spans_.begin() + static_cast<long>(c.spans_first), spans_.begin() + static_cast<long>(c.spans_end));
  std::sort(sorted.begin(), sorted.end(), [](const RowSpan& l, const RowSpan& r) { return l.y != r.y ? l.y < r.y : l.span.a < r.span.a; });
  out.clear(c.box.y);
  for (const RowSpan& k : sorted) out.add(k.y, k.span.a, k.span.b);
  out.reach(c.box.y + c.box.height - 1);
}

void ComponentFill::begin(cv::Size image_size) {
  prepare(image_size);
  // A search fills at most one component per pixel. Where that many more stamps would wrap the
  // counter round, the stamps start again from 0 (once in 2³² fills).
  if (generation_ > std::numeric_limits<std::uint32_t>::max() - stamp_.size() - 1)
    std::fill(stamp_.begin(), stamp_.end(), 0), generation_ = 0;
  first_ = generation_ + 1;
  spans_.clear(), ++search_;
}

bool ComponentFill::isSeed(const cv::Mat& seg, const cv::Rect& roi, int lo, int hi, int x, int y) const {
  if (!roi.contains({x, y})) return false;
  const std::uint8_t g = seg.at<std::uint8_t>(y - roi.y, x - roi.x);
  return g >= lo && g <= hi && !filledBefore(static_cast<std::size_t>(y) * width_ + x);
}

std::vector<FilledComponent> ComponentFill::all(const cv::Mat& seg, const cv::Rect& roi, cv::Size image_size, int lo, int hi,
                                                int step) {
  std::vector<FilledComponent> out;
  for (int y = roi.y + step / 2; y < roi.y + roi.height; y += step)
    for (int x = roi.x + step / 2; x < roi.x + roi.width; x += step)
      if (isSeed(seg, roi, lo, hi, x, y)) out.push_back(fill(seg, roi, image_size, lo, hi, x, y));
  return out;
}

namespace {

/// Counts the grey levels of row y's pixels x0 … x1 (image coordinates) outside `spans` (its
/// spans left to right) into `h`; returns how many.
int countOutside(const std::uint8_t* g, int x0, int x1, std::span<const Span> spans, std::array<int, 256>& h) {
  int n = 0, x = x0;
  for (const Span& k : spans) {
    for (; x < std::min(k.a, x1 + 1); ++x) ++h[g[x]], ++n;
    x = std::max(x, k.b + 1);
  }
  for (; x <= x1; ++x) ++h[g[x]], ++n;
  return n;
}

}  // namespace

ComponentLevels componentLevels(const cv::Mat& grey, const cv::Rect& box, double area_px, double mu20, double mu02, double mu11,
                                const RowSpans& own) {
  ComponentLevels out;
  const double det = (mu20 * mu02 - mu11 * mu11) / (area_px * area_px);  // of the covariance, px⁴
  // A filled ellipse of second moments μ has semi-axes 2√λ: area 4π√det(μ/m00).
  out.fill = det > 0 ? area_px / (4 * std::numbers::pi * std::sqrt(det)) : 0;
  // The box with a border of 6 px, clipped to the image: the ring's outer edge.
  const cv::Rect frame(0, 0, grey.cols, grey.rows);
  const cv::Rect outer = cv::Rect(box.x - 6, box.y - 6, box.width + 12, box.height + 12) & frame;
  // The ring's inner edge: the component dilated by OpenCV's 7×7 ellipse (as cv::dilate gave it).
  thread_local RowSpans near, filled, core;  // reused: a component a frame, each its own size
  dilate(own, ellipseHalfWidths(), outer, near);
  // The interior whose level is read: holes filled (as the outer contour drawn filled), eroded by
  // 3×3 with the image's edge as cv::erode's border; the filled component where that leaves < 4.
  fillHoles(own, box, filled);
  erode3x3(filled, frame, core);
  if (core.count() < 4) core = filled;
  std::array<int, 256> inside{}, ring{}, steps{};
  int n_inside = 0, n_ring = 0, n_steps = 0;
  thread_local std::vector<Span> near_or_core;
  for (int y = outer.y; y < outer.y + outer.height; ++y) {
    const std::uint8_t* g = grey.ptr<std::uint8_t>(y);
    for (const Span& k : core.row(y))
      for (int x = k.a; x <= k.b; ++x) ++inside[g[x]], ++n_inside;
    // The ring: neither near nor interior (a hole wider than 6 px is interior, not near).
    near_or_core.assign(near.row(y).begin(), near.row(y).end());
    near_or_core.insert(near_or_core.end(), core.row(y).begin(), core.row(y).end());
    std::sort(near_or_core.begin(), near_or_core.end(), [](const Span& l, const Span& r) { return l.a < r.a; });
    n_ring += countOutside(g, outer.x, outer.x + outer.width - 1, near_or_core, ring);
    // The steps between neighbours that are both not near.
    int x = outer.x;
    auto stepsTo = [&](int end) {  // the pairs within x … end − 1
      for (; x + 1 < end; ++x) ++steps[static_cast<std::size_t>(std::abs(g[x + 1] - g[x]))], ++n_steps;
    };
    for (const Span& k : near.row(y)) stepsTo(k.a), x = k.b + 1;
    stepsTo(outer.x + outer.width);
  }
  out.level = medianOfHistogram(inside, n_inside), out.surround = medianOfHistogram(ring, n_ring);
  // The surround's pixel noise from its neighbours' differences (so that a surround of several
  // flat surfaces, table and finger, is not taken for noise): σ = 1.4826 · median|Δ| / √2.
  out.noise = 1.4826 * medianOfHistogram(steps, n_steps) / std::numbers::sqrt2;
  return out;
}

}  // namespace rhecs::vision
