#include "blob_tracker.hpp"

#include "component_fill.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace rhecs::vision {

struct BlobTracker::Candidate {
  cv::Rect box;  ///< image coordinates
  int area_px = 0;
  Eigen::Vector2d centroid_px{0, 0};
  cv::Point pixel;  ///< one pixel of it (image coordinates): where findBlob starts its fill
  bool cut = false;  ///< touches the search window's edge inside the image: not all of it was seen
  double fill = 0, level = 0, surround = 0, noise = 0;
  FilledComponent pixels;  ///< its pixels, in the thread's ComponentFill until the next search
};

namespace {

cv::Rect around(const Eigen::Vector2d& c, double half_px, const cv::Mat& image) {
  const int h = static_cast<int>(std::ceil(half_px));
  const int u = static_cast<int>(std::lround(c.x())), v = static_cast<int>(std::lround(c.y()));
  return cv::Rect(u - h, v - h, 2 * h + 1, 2 * h + 1) & cv::Rect(0, 0, image.cols, image.rows);
}

double medianOf(std::vector<std::uint8_t>& v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

/// The thread's components: valid from one components() call until the next.
ComponentFill& threadFill() {
  thread_local ComponentFill fill;
  return fill;
}

/// The component's fill of its moment ellipse, and the medians of its interior's grey levels and
/// of the ring 3–6 px around it (its surround: what the learned threshold separates it from).
/// Returns its pixels as runs, for its centre (the thread's scratch set, until the next call).
const RowSpans& describe(const cv::Mat& grey, BlobTracker::Candidate& c) {
  const FilledComponent& p = c.pixels;
  thread_local RowSpans own;
  threadFill().spans(p, own);
  const ComponentLevels l = componentLevels(grey, c.box, c.area_px, p.mu20, p.mu02, p.mu11, own);
  c.fill = l.fill, c.level = l.level, c.surround = l.surround, c.noise = l.noise;
  return own;
}

/// The connected components (8-connected) of the pixels of `roi` in [lo, hi], smoothed and opened
/// if asked: first those holding the pixels `firsts`, then those that a grid of `step` meets (0: none).
std::vector<BlobTracker::Candidate> components(const cv::Mat& grey, const cv::Rect& roi, int lo, int hi, int smooth_radius_px,
                                               int open_radius_px, int step, const std::vector<cv::Point>& firsts) {
  // What is segmented: a view of the image itself, or a new image (never written into the view).
  cv::Mat seg = grey(roi);
  if (smooth_radius_px > 0) {
    // Segmented on a box mean: pixel noise shrinks by its width (σ = 16 → 5.3 at 3×3), so that
    // neither the marker's own pixels drop out nor the surround's join it.
    const int k = 2 * smooth_radius_px + 1;
    cv::Mat smoothed;
    cv::blur(grey(roi), smoothed, {k, k}, {-1, -1}, cv::BORDER_REPLICATE);
    seg = smoothed;
  }
  if (open_radius_px > 0) {
    const int k = 2 * open_radius_px + 1;
    cv::Mat mask, opened;
    cv::inRange(seg, cv::Scalar(lo), cv::Scalar(hi), mask);
    cv::morphologyEx(mask, opened, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, {k, k}));
    seg = opened, lo = hi = 255;
  }
  ComponentFill& fill = threadFill();
  fill.begin(grey.size());
  std::vector<FilledComponent> found;
  for (const cv::Point& p : firsts)
    if (fill.isSeed(seg, roi, lo, hi, p.x, p.y)) found.push_back(fill.fill(seg, roi, grey.size(), lo, hi, p.x, p.y));
  if (step > 0)
    for (FilledComponent& c : fill.all(seg, roi, grey.size(), lo, hi, step)) found.push_back(c);
  const cv::Rect frame(0, 0, grey.cols, grey.rows);
  std::vector<BlobTracker::Candidate> out(found.size());
  for (std::size_t i = 0; i < found.size(); ++i) {
    BlobTracker::Candidate& c = out[i];
    c.pixels = found[i];
    c.box = found[i].box, c.area_px = found[i].area_px, c.pixel = found[i].seed;
    // The centroid rounded as OpenCV's labelling gave it: the window's own sums over the area.
    const std::int64_t n = c.area_px;
    c.centroid_px = {static_cast<double>(found[i].sum_x - n * roi.x) / static_cast<double>(n) + roi.x,
                     static_cast<double>(found[i].sum_y - n * roi.y) / static_cast<double>(n) + roi.y};
    c.pixels.centroid_px = c.centroid_px;  // what the centre's measurement starts from
    c.cut = (c.box.x == roi.x && roi.x > 0) || (c.box.y == roi.y && roi.y > 0) ||
            (c.box.br().x == roi.br().x && roi.br().x < frame.width) || (c.box.br().y == roi.br().y && roi.br().y < frame.height);
  }
  return out;
}

/// The pixel noise σ of `roi` from horizontal neighbours' differences, as describe() measures a
/// ring's: a scene of flat surfaces has few edges, which the median ignores. Every second row:
/// as good an estimate, at half the cost of a whole image.
double noiseOf(const cv::Mat& grey, const cv::Rect& roi) {
  thread_local std::vector<std::uint8_t> steps;
  steps.clear();
  for (int y = roi.y; y < roi.y + roi.height; y += 2) {
    const std::uint8_t* row = grey.ptr<std::uint8_t>(y);
    for (int x = roi.x; x + 1 < roi.x + roi.width; ++x)
      steps.push_back(static_cast<std::uint8_t>(std::abs(row[x + 1] - row[x])));
  }
  return 1.4826 * medianOf(steps) / std::numbers::sqrt2;
}

/// The box-mean radius that keeps 3 σ of noise within `margin` grey levels (a (2r + 1)² mean
/// divides σ by 2r + 1), at most `max_radius_px`; 0 where the raw pixels keep it already.
int smoothingFor(double noise, double margin, int max_radius_px) {
  const double width = margin > 0 ? 3 * noise / margin : 1e9;
  return width <= 1 ? 0 : std::min(max_radius_px, static_cast<int>(std::ceil((width - 1) / 2)));
}

std::string fmt(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", v);
  return b;
}

}  // namespace

std::optional<Eigen::Vector2d> BlobTracker::predicted() const {
  if (!last_) return std::nullopt;
  if (!previous_) return last_;
  return *last_ + (*last_ - *previous_);  // constant velocity over the last two frames
}

TrackResult BlobTracker::start(const cv::Mat& grey, const Eigen::Vector2d& initial_px) {
  last_.reset(), previous_.reset(), lost_frames_ = 0, last_area_px_ = 0, seed_levels_.reset();
  const cv::Rect frame(0, 0, grey.cols, grey.rows);
  const cv::Point at(static_cast<int>(std::lround(initial_px.x())), static_cast<int>(std::lround(initial_px.y())));
  if (!frame.contains(at)) return {false, {}, "initial_px lies outside the image", false};
  // A local window's two modes: the blob and its surround, once the window is larger than the
  // blob (a large, unevenly lit blob fills a small window: it is grown until the blob fits).
  std::string why = "no blob at initial_px (" + fmt(initial_px.x()) + ", " + fmt(initial_px.y()) + ")";
  for (double half = rules_.window_px;; half *= 2) {
    const cv::Rect roi = around(initial_px, half, grey);
    double darkest = 0, brightest = 0;
    cv::minMaxLoc(grey(roi), &darkest, &brightest);
    if (brightest - darkest < rules_.shape.min_contrast && roi == frame)
      return {false, {}, "no blob at initial_px: the image around it is flat", false};
    std::string fails;
    if (const auto c = splitAt(grey, roi, at, fails)) {
      learn(*c);
      last_area_px_ = c->area_px;
      return begin(grey, c->centroid_px, std::sqrt(c->area_px / std::numbers::pi));
    }
    if (!fails.empty()) why = "no blob at initial_px: " + fails;
    if (roi == frame) return {false, {}, why, false};
  }
}

/// Where the window holds three surfaces (the ball, the table, the dark finger), the split of the
/// first two from the third leaves the blob joined to the table: it is split again, Otsu over the
/// levels on the blob's side of the first split only. The blob's side: that of the median of the
/// 3×3 pixels around `at`.
std::optional<BlobTracker::Candidate> BlobTracker::splitAt(const cv::Mat& grey, const cv::Rect& roi, const cv::Point& at,
                                                           std::string& why) {
  cv::Mat patch = grey(around(Eigen::Vector2d(at.x, at.y), 1, grey)).clone();
  std::vector<std::uint8_t> v(patch.begin<std::uint8_t>(), patch.end<std::uint8_t>());
  const double seed_level = medianOf(v);
  int lo = 0, hi = 255;
  for (int split = 0; split < 3 && hi - lo > rules_.shape.min_contrast; ++split) {
    cv::Mat levels, ignored;
    cv::Mat(grey(roi).clone().reshape(1, 1)).copyTo(levels);
    std::vector<std::uint8_t> in;
    for (int k = 0; k < levels.cols; ++k)
      if (const std::uint8_t g = levels.at<std::uint8_t>(0, k); g >= lo && g <= hi) in.push_back(g);
    if (in.size() < 2) break;
    const int t = static_cast<int>(cv::threshold(cv::Mat(1, static_cast<int>(in.size()), CV_8U, in.data()), ignored, 0, 255,
                                                 cv::THRESH_BINARY | cv::THRESH_OTSU));
    bright_ = seed_level > t;
    if (bright_) lo = t + 1;
    else hi = t;
    // The component under the 3×3 pixels around `at`, in raster order: the first of them filled.
    std::vector<cv::Point> around_at;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) around_at.push_back(at + cv::Point(dx, dy));
    const auto comps = components(grey, roi, lo, hi, 0, rules_.open_radius_px, 0, around_at);
    if (comps.empty()) break;
    Candidate c = comps[0];
    describe(grey, c);
    why = failure(c, false);
    if (why.empty()) return c;
    // Joined to its surround (or cut by the window): split again.
  }
  return std::nullopt;
}

TrackResult BlobTracker::startSearch(const cv::Mat& grey, const cv::Rect& roi_in, int intensity_min, int intensity_max) {
  last_.reset(), previous_.reset(), lost_frames_ = 0, last_area_px_ = 0, seed_levels_.reset();
  cv::Rect roi = roi_in & cv::Rect(0, 0, grey.cols, grey.rows);
  if (!rules_.bounds_px.empty()) roi &= rules_.bounds_px;
  if (roi.empty()) return {false, {}, "the search window lies outside region_px", false};
  // Where the marker lies, roughly: its levels on a box mean, as smoothed as keeps 3 σ of the
  // image's noise within half the window (a marker mid-window stays in it; the table's noise,
  // a quarter of whose raw pixels fall in 215–240 at σ = 24, mostly leaves it).
  const int smooth =
      smoothingFor(noiseOf(grey, roi), (intensity_max - intensity_min) / 2.0, rules_.smooth_radius_px);
  // Every pixel a seed: the box mean shrinks a marker to its core, which may be smaller than a
  // grid of min_area_px would meet (once, at the start).
  const std::vector<Candidate> found = components(grey, roi, intensity_min, intensity_max, smooth, rules_.open_radius_px, 1, {});
  std::optional<Candidate> best;
  std::string why = "no component of grey levels " + std::to_string(intensity_min) + "–" + std::to_string(intensity_max) +
                    " passes the shape test with its level in that window";
  for (const Candidate& k : found) {
    if (k.area_px < std::min(3, rules_.shape.min_area_px)) continue;  // a noise speck says nothing
    // The box mean shrinks a marker to its core: the blob itself is split from its surround
    // around it, as at initial_px, and must pass the shape test with its own level in the window.
    const double half = 2 * std::sqrt(k.area_px / std::numbers::pi) + rules_.window_px;
    const cv::Point at(static_cast<int>(std::lround(k.centroid_px.x())), static_cast<int>(std::lround(k.centroid_px.y())));
    std::string fails;
    cv::Rect local = around(k.centroid_px, half, grey);
    if (!rules_.bounds_px.empty()) local &= rules_.bounds_px;
    const auto c = splitAt(grey, local, at, fails);
    if (!c || c->level < intensity_min || c->level > intensity_max) continue;
    if (!best || betterPick(rules_.pick, c->area_px, c->centroid_px, best->area_px, best->centroid_px)) best = c;
  }
  if (!best) return {false, {}, why, false};
  bright_ = best->level > best->surround;
  learn(*best);
  last_area_px_ = best->area_px;
  return begin(grey, best->centroid_px, std::sqrt(best->area_px / std::numbers::pi));
}

TrackResult BlobTracker::start(const cv::Mat& grey, const Blob& seed, int intensity_min, int intensity_max) {
  last_.reset(), previous_.reset(), lost_frames_ = 0, last_area_px_ = 0, seed_levels_.reset();
  low_ = intensity_min, high_ = intensity_max;
  bright_ = true;
  // The seed's own window finds it again; its grey levels and its surround's then set the window.
  const double radius = std::sqrt(seed.area_px / std::numbers::pi);
  TrackResult r = search(grey, around(seed.centre_px, radius + rules_.window_px, grey), seed.centre_px, false);
  if (!r.found) return r;
  bright_ = level_ > surround_;
  return begin(grey, seed.centre_px, radius);
}

/// After the seed's window is learned: the blob found again with the learned window, nearest `at`.
TrackResult BlobTracker::begin(const cv::Mat& grey, const Eigen::Vector2d& at, double radius_px) {
  last_.reset(), previous_.reset();
  TrackResult r = search(grey, around(at, radius_px + rules_.window_px, grey), at, false);
  if (!r.found) last_area_px_ = 0;
  return r;
}

TrackResult BlobTracker::track(const cv::Mat& grey) {
  if (!last_) return {false, {}, "not started", false};
  const double reach = radius_px_ + rules_.window_px;
  TrackResult r;
  if (lost_frames_ == 0) {
    r = search(grey, around(*predicted(), reach, grey), *predicted(), true);
  } else {
    // Lost: for a while around where it would be had it kept its velocity, the window widened by
    // 2 px per lost frame for the velocity's error; then the whole image. Not faster: another
    // marker like it may lie just beyond the window (on mire-2, 66 px away).
    const Eigen::Vector2d velocity = previous_ ? Eigen::Vector2d(*last_ - *previous_) : Eigen::Vector2d::Zero();
    const Eigen::Vector2d at = *last_ + velocity * (lost_frames_ + 1);
    const double half = lost_frames_ <= rules_.search_frames ? reach + 2.0 * lost_frames_ : grey.cols + grey.rows;
    r = search(grey, around(at, half, grey), at, true, lost_frames_ > rules_.search_frames);
    if (r.found) r.reacquired = true, previous_.reset();  // its velocity is unknown after the gap
  }
  if (!r.found) ++lost_frames_;
  else lost_frames_ = 0;
  return r;
}

void BlobTracker::learn(const Candidate& c) {
  level_ = seed_levels_ && previous_ ? (2 * level_ + c.level) / 3 : c.level, surround_ = c.surround;
  if (!seed_levels_) {
    seed_levels_ = {c.level, c.surround};
    // A hand-set window holds the blob while its pixels' noise stays 3 σ inside the window's edge
    // on the surround's side; beyond that (the ball of 250 against 241–255 at σ = 24, its noisy
    // pixels clipped at 255) its component comes out ragged, fails the fill test in a quarter of
    // the frames, and the window is learned instead.
    const double edge = c.level > c.surround ? c.level - rules_.intensity_min : rules_.intensity_max - c.level;
    learned_window_ = rules_.level == Level::Learned || (rules_.level == Level::Window && 3 * c.noise > edge);
  } else if (std::abs(level_ - learned_at_) < 3) return;  // hold the window through jitter: it moved the centre's first guess
  learned_at_ = level_;
  // Illumination scales the blob's and its surround's levels alike: the surround is the seed's,
  // scaled as the blob's own level has, not what happens to lie around it now (the box's marker
  // beside the fingertip would raise the threshold into the ball's rim).
  const double scale = seed_levels_->first > 0 ? level_ / seed_levels_->first : 1.0;
  const double surround = seed_levels_->second * scale;
  const double t = surround + rules_.threshold_fraction * (level_ - surround);
  // Smoothed as far as it takes to keep the threshold 3 σ from both levels (a (2r + 1)² mean
  // divides σ by 2r + 1), up to smooth_radius_px; not at all where the noise is that far already,
  // so that the raw rim stays sharp for the centre's first guess.
  smooth_px_ = smoothingFor(c.noise, std::min(std::abs(t - surround), std::abs(level_ - t)), rules_.smooth_radius_px);
  if (!learned_window_) return;
  bright_ = level_ > surround;
  // As wide again beyond the blob's own level, as vpDot2's window around its mean.
  const double beyond = 2 * level_ - t;
  low_ = static_cast<int>(std::floor(bright_ ? t : beyond)) + 1;
  high_ = static_cast<int>(std::floor(bright_ ? beyond : t));
  low_ = std::clamp(low_, 0, 255), high_ = std::clamp(high_, 0, 255);
}

/// Why `c` is not the blob, or "" if it is.
std::string BlobTracker::failure(const Candidate& c, bool check_area, bool described) const {
  const ShapeRules& s = rules_.shape;
  if (c.cut) return "cut by the search window (larger than the window reaches)";
  if (c.area_px < s.min_area_px || c.area_px > s.max_area_px)
    return "area " + std::to_string(c.area_px) + " px outside " + std::to_string(s.min_area_px) + "–" + std::to_string(s.max_area_px);
  if (check_area && last_area_px_ > 0 && (c.area_px * s.area_ratio < last_area_px_ || c.area_px > last_area_px_ * s.area_ratio))
    return "area " + std::to_string(c.area_px) + " px, last " + fmt(last_area_px_) + " px (ratio limit " + fmt(s.area_ratio) + ")";
  if (!described) return {};
  if (c.fill < s.min_fill) return "fill of its moment ellipse " + fmt(c.fill) + " < " + fmt(s.min_fill) + " (not blob-shaped)";
  if (std::abs(c.level - c.surround) < s.min_contrast)
    return "contrast to its surround " + fmt(std::abs(c.level - c.surround)) + " < " + fmt(s.min_contrast) + " grey levels";
  return {};
}

TrackResult BlobTracker::search(const cv::Mat& grey, cv::Rect roi, const Eigen::Vector2d& at, bool check_area, bool whole_image) {
  if (!rules_.bounds_px.empty()) roi &= rules_.bounds_px;
  if (roi.empty()) return {false, {}, "the search window lies outside region_px", false};
  int lo = low_, hi = high_;
  if (rules_.level == Level::Otsu) {
    cv::Mat ignored;
    const int t = static_cast<int>(cv::threshold(grey(roi), ignored, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU));
    lo = bright_ ? t + 1 : 0, hi = bright_ ? 255 : t;
  }
  // Why a component is not the blob, or "" once it has been accepted as the blob.
  auto consider = [&](Candidate& c, std::optional<Blob>& blob) {
    // The area first: only a component that passes it is worth its levels.
    std::string why = failure(c, check_area, false);
    if (!why.empty()) return why;
    const RowSpans& own = describe(grey, c);
    if (why = failure(c, check_area); !why.empty()) return why;
    blob = measureFilled(grey, c.pixels, own, rules_.centre, smooth_px_ == 0 && rules_.open_radius_px == 0);
    if (!blob) return std::string("no sub-pixel centre");
    accept(c, *blob);
    return std::string();
  };
  std::optional<Blob> blob;
  // The component under the predicted pixel (or the 3×3 around it) first: when it is the blob, as
  // it is while tracking goes well, nothing else in the window is filled.
  const cv::Point p(static_cast<int>(std::lround(at.x())), static_cast<int>(std::lround(at.y())));
  std::vector<cv::Point> under{p};
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx)
      if (dx || dy) under.push_back(p + cv::Point(dx, dy));
  std::vector<Candidate> first = components(grey, roi, lo, hi, smooth_px_, rules_.open_radius_px, 0, under);
  if (!first.empty() && first[0].area_px >= std::min(3, rules_.shape.min_area_px) && consider(first[0], blob).empty())
    return {true, *blob, {}, false};
  // Else every component in the window (every pixel a seed: a thin one that a grid would miss
  // may pass the shape test too), the nearest first; in the whole image, those the first
  // detection's grid meets (a pixel a seed would cost milliseconds a frame while it stays lost).
  const int step = whole_image ? gridStepFor(rules_.shape.min_area_px) : 1;
  std::vector<Candidate> comps = components(grey, roi, lo, hi, smooth_px_, rules_.open_radius_px, step, under);
  std::vector<std::size_t> order(comps.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  auto distance = [&](std::size_t i) { return (comps[i].centroid_px - at).squaredNorm(); };
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return distance(a) < distance(b); });
  std::string nearest_failure;
  for (const std::size_t i : order) {
    Candidate& c = comps[i];
    if (c.area_px < std::min(3, rules_.shape.min_area_px)) continue;  // a noise speck says nothing
    const std::string why = consider(c, blob);
    if (why.empty()) return {true, *blob, {}, false};
    if (nearest_failure.empty())
      nearest_failure = "nearest component (" + fmt(c.centroid_px.x()) + ", " + fmt(c.centroid_px.y()) + "): " + why;
  }
  if (!nearest_failure.empty()) return {false, {}, nearest_failure, false};
  return {false, {}, "no component of grey levels " + std::to_string(lo) + "–" + std::to_string(hi) + " within the search window", false};
}

void BlobTracker::accept(const Candidate& c, const Blob& blob) {
  previous_ = last_, last_ = blob.centre_px;
  // The area and level to compare with are running means (a third of the new each frame): at
  // high noise one frame's area and median jitter by tens of percent, the marker's do not.
  const bool first = last_area_px_ <= 0 || !previous_;
  last_area_px_ = first ? c.area_px : (2 * last_area_px_ + c.area_px) / 3;
  radius_px_ = std::sqrt(last_area_px_ / std::numbers::pi);
  learn(c);  // illumination drifts: the window follows the blob's own levels
}

}  // namespace rhecs::vision
