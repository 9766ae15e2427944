#include "component_fill.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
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
  return c;
}

void ComponentFill::begin(cv::Size image_size) {
  prepare(image_size);
  // A search fills at most one component per pixel. Where that many more stamps would wrap the
  // counter round, the stamps start again from 0 (once in 2³² fills).
  if (generation_ > std::numeric_limits<std::uint32_t>::max() - stamp_.size() - 1)
    std::fill(stamp_.begin(), stamp_.end(), 0), generation_ = 0;
  first_ = generation_ + 1;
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

/// The mask `in` (W wide) dilated by OpenCV's 7×7 ellipse, outside the window nothing (as
/// cv::dilate's border): the ring's inner edge. A run of the mask at a time.
void dilateByEllipse7(const std::vector<std::uint8_t>& in, int W, std::vector<std::uint8_t>& near) {
  const int H = static_cast<int>(in.size()) / W;
  near.assign(in.size(), 0);
  const auto& hw = ellipseHalfWidths();
  for (int y = 0; y < H; ++y) {
    const std::uint8_t* row = &in[static_cast<std::size_t>(y) * W];
    for (int x = 0; x < W; ++x) {
      if (!row[x]) continue;
      int b = x;
      while (b + 1 < W && row[b + 1]) ++b;
      for (int dy = -3; dy <= 3; ++dy) {
        const int ny = y + dy, w = hw[static_cast<std::size_t>(dy + 3)];
        if (ny < 0 || ny >= H) continue;
        std::uint8_t* out = &near[static_cast<std::size_t>(ny) * W];
        std::fill(out + std::max(0, x - w), out + std::min(W - 1, b + w) + 1, std::uint8_t{1});
      }
      x = b;
    }
  }
}

/// The interior whose level is read: the component (its `box` within the mask `in` over
/// `outer`) with its holes filled, as its outer contour drawn filled, then eroded by 3×3; the
/// filled component itself where that leaves fewer than 4 pixels. Returned as a mask over the
/// box padded by one pixel all round ((box.width + 2) wide).
void interiorOf(const std::vector<std::uint8_t>& in, const cv::Rect& box, const cv::Rect& outer, std::vector<std::uint8_t>& core) {
  const int W = outer.width, bx = box.x - outer.x, by = box.y - outer.y, pw = box.width + 2, ph = box.height + 2;
  // Filled: every pixel of the box the background cannot reach from the box's edge (4-connected,
  // the background of an 8-connected shape; beyond the box all is background). On the padding:
  // beyond the image counts as inside (cv::erode's border), beyond the box within it as outside.
  thread_local std::vector<std::uint8_t> filled, rows;
  thread_local std::vector<std::pair<int, int>> stack;
  filled.assign(static_cast<std::size_t>(pw) * ph, 1);
  auto p = [pw](int x, int y) { return static_cast<std::size_t>(y + 1) * pw + (x + 1); };  // box coordinates
  for (int y = -1; y <= box.height; ++y)
    for (int x = -1; x <= box.width; ++x)
      if (x < 0 || y < 0 || x == box.width || y == box.height) {
        const int ox = bx + x, oy = by + y;
        filled[p(x, y)] = ox < 0 || oy < 0 || ox >= W || oy >= outer.height;
      }
  stack.clear();
  auto push = [&](int x, int y) {
    if (x < 0 || y < 0 || x >= box.width || y >= box.height || !filled[p(x, y)] || in[static_cast<std::size_t>(by + y) * W + bx + x])
      return;
    filled[p(x, y)] = 0, stack.push_back({x, y});
  };
  for (int x = 0; x < box.width; ++x) push(x, 0), push(x, box.height - 1);
  for (int y = 0; y < box.height; ++y) push(0, y), push(box.width - 1, y);
  while (!stack.empty()) {
    const auto [x, y] = stack.back();
    stack.pop_back();
    push(x - 1, y), push(x + 1, y), push(x, y - 1), push(x, y + 1);
  }
  // The 3×3 erosion, separable: rows, then columns; the padding itself is never interior.
  rows.assign(filled.size(), 0), core.assign(filled.size(), 0);
  for (int y = -1; y <= box.height; ++y)
    for (int x = 0; x < box.width; ++x) rows[p(x, y)] = filled[p(x - 1, y)] & filled[p(x, y)] & filled[p(x + 1, y)];
  int count = 0;
  for (int y = 0; y < box.height; ++y)
    for (int x = 0; x < box.width; ++x) count += core[p(x, y)] = rows[p(x, y - 1)] & rows[p(x, y)] & rows[p(x, y + 1)];
  if (count >= 4) return;
  for (int y = 0; y < box.height; ++y)
    for (int x = 0; x < box.width; ++x) core[p(x, y)] = filled[p(x, y)];
}

}  // namespace

ComponentLevels componentLevelsOfMask(const cv::Mat& grey, const cv::Rect& box, const cv::Rect& outer,
                                      const std::vector<std::uint8_t>& in, double area_px, double mu20, double mu02, double mu11) {
  ComponentLevels out;
  const double det = (mu20 * mu02 - mu11 * mu11) / (area_px * area_px);  // of the covariance, px⁴
  // A filled ellipse of second moments μ has semi-axes 2√λ: area 4π√det(μ/m00).
  out.fill = det > 0 ? area_px / (4 * std::numbers::pi * std::sqrt(det)) : 0;
  thread_local std::vector<std::uint8_t> near, core;
  dilateByEllipse7(in, outer.width, near);
  interiorOf(in, box, outer, core);
  const int W = outer.width, bx = box.x - outer.x, by = box.y - outer.y, pw = box.width + 2;
  std::array<int, 256> inside{}, ring{}, steps{};
  int n_inside = 0, n_ring = 0, n_steps = 0;
  for (int y = 0; y < outer.height; ++y) {
    const std::uint8_t* g = grey.ptr<std::uint8_t>(outer.y + y) + outer.x;
    const std::uint8_t* nr = &near[static_cast<std::size_t>(y) * W];
    const bool box_row = y >= by && y < by + box.height;
    const std::uint8_t* cr = box_row ? &core[static_cast<std::size_t>(y - by + 1) * pw + 1] : nullptr;  // indexed by x − bx
    for (int x = 0; x < W; ++x) {
      if (box_row && x >= bx && x < bx + box.width && cr[x - bx]) ++inside[g[x]], ++n_inside;
      else if (!nr[x]) ++ring[g[x]], ++n_ring;
      if (x + 1 < W && !nr[x] && !nr[x + 1]) ++steps[static_cast<std::size_t>(std::abs(g[x + 1] - g[x]))], ++n_steps;
    }
  }
  out.level = medianOfHistogram(inside, n_inside), out.surround = medianOfHistogram(ring, n_ring);
  // The surround's pixel noise from its neighbours' differences (so that a surround of several
  // flat surfaces, table and finger, is not taken for noise): σ = 1.4826 · median|Δ| / √2.
  out.noise = 1.4826 * medianOfHistogram(steps, n_steps) / std::numbers::sqrt2;
  return out;
}

}  // namespace rhecs::vision
