#include "blob_tracker.hpp"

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

/// The component's fill of its moment ellipse, and the medians of its interior's grey levels and
/// of the ring 3–6 px around it (its surround: what the learned threshold separates it from).
void describe(const cv::Mat& grey, const cv::Mat& labels, const cv::Rect& roi, int label, BlobTracker::Candidate& c) {
  const cv::Mat own = labels(c.box - roi.tl()) == label;
  const cv::Moments m = cv::moments(own, true);
  const double det = (m.mu20 * m.mu02 - m.mu11 * m.mu11) / (m.m00 * m.m00);  // of the covariance, px⁴
  // A filled ellipse of second moments μ has semi-axes 2√λ: area 4π√det(μ/m00).
  c.fill = det > 0 ? m.m00 / (4 * std::numbers::pi * std::sqrt(det)) : 0;
  const cv::Rect frame(0, 0, grey.cols, grey.rows);
  const cv::Rect outer = cv::Rect(c.box.x - 6, c.box.y - 6, c.box.width + 12, c.box.height + 12) & frame;
  cv::Mat in(outer.size(), CV_8U, cv::Scalar(0)), near, core;
  own.copyTo(in(c.box - outer.tl()));
  cv::dilate(in, near, cv::getStructuringElement(cv::MORPH_ELLIPSE, {7, 7}));
  // The blob's level from its interior with the holes filled: a component segmented from noisy
  // pixels holds only those above the threshold, and their median would be biased upwards.
  std::vector<std::vector<cv::Point>> contour;
  cv::findContours(in.clone(), contour, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  cv::Mat filled(in.size(), CV_8U, cv::Scalar(0));
  cv::drawContours(filled, contour, -1, cv::Scalar(255), cv::FILLED);
  cv::erode(filled, core, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
  if (cv::countNonZero(core) < 4) core = filled;
  thread_local std::vector<std::uint8_t> inside, ring, steps;
  inside.clear(), ring.clear(), steps.clear();
  auto inRing = [&](int x, int y) { return !in.at<std::uint8_t>(y, x) && !near.at<std::uint8_t>(y, x); };
  for (int y = 0; y < outer.height; ++y)
    for (int x = 0; x < outer.width; ++x) {
      const std::uint8_t g = grey.at<std::uint8_t>(outer.y + y, outer.x + x);
      if (core.at<std::uint8_t>(y, x)) inside.push_back(g);
      else if (!near.at<std::uint8_t>(y, x)) ring.push_back(g);
      if (x + 1 < outer.width && inRing(x, y) && inRing(x + 1, y))
        steps.push_back(static_cast<std::uint8_t>(std::abs(grey.at<std::uint8_t>(outer.y + y, outer.x + x + 1) - g)));
    }
  c.level = medianOf(inside), c.surround = medianOf(ring);
  // The surround's pixel noise from its neighbours' differences (so that a surround of several
  // flat surfaces, table and finger, is not taken for noise): σ = 1.4826 · median|Δ| / √2.
  c.noise = 1.4826 * medianOf(steps) / std::numbers::sqrt2;
}

/// The connected components (8-connected) of the pixels of `roi` in [lo, hi], smoothed and opened if asked.
std::vector<BlobTracker::Candidate> components(const cv::Mat& grey, const cv::Rect& roi, int lo, int hi, int smooth_radius_px,
                                               int open_radius_px, cv::Mat& labels) {
  cv::Mat mask, stats, centroids, smoothed;
  if (smooth_radius_px > 0) {
    // Segmented on a box mean: pixel noise shrinks by its width (σ = 16 → 5.3 at 3×3), so that
    // neither the marker's own pixels drop out nor the surround's join it.
    const int k = 2 * smooth_radius_px + 1;
    cv::blur(grey(roi), smoothed, {k, k}, {-1, -1}, cv::BORDER_REPLICATE);
  } else {
    smoothed = grey(roi);
  }
  cv::inRange(smoothed, cv::Scalar(lo), cv::Scalar(hi), mask);
  if (open_radius_px > 0) {
    const int k = 2 * open_radius_px + 1;
    cv::morphologyEx(mask, mask, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, {k, k}));
  }
  // Wu's sequential labelling: the default may go parallel, whose start-up costs more than a
  // tracking window's labelling.
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S, cv::CCL_WU);
  const cv::Rect frame(0, 0, grey.cols, grey.rows);
  std::vector<BlobTracker::Candidate> out(static_cast<std::size_t>(std::max(0, n - 1)));
  for (int i = 1; i < n; ++i) {
    BlobTracker::Candidate& c = out[static_cast<std::size_t>(i - 1)];
    c.box = cv::Rect(stats.at<int>(i, cv::CC_STAT_LEFT) + roi.x, stats.at<int>(i, cv::CC_STAT_TOP) + roi.y,
                     stats.at<int>(i, cv::CC_STAT_WIDTH), stats.at<int>(i, cv::CC_STAT_HEIGHT));
    c.area_px = stats.at<int>(i, cv::CC_STAT_AREA);
    c.centroid_px = {centroids.at<double>(i, 0) + roi.x, centroids.at<double>(i, 1) + roi.y};
    c.cut = (c.box.x == roi.x && roi.x > 0) || (c.box.y == roi.y && roi.y > 0) ||
            (c.box.br().x == roi.br().x && roi.br().x < frame.width) || (c.box.br().y == roi.br().y && roi.br().y < frame.height);
  }
  // One pixel of each: the first in raster order.
  std::vector<bool> seen(out.size(), false);
  for (int y = 0; y < labels.rows; ++y)
    for (int x = 0; x < labels.cols; ++x)
      if (const int l = labels.at<int>(y, x); l > 0 && !seen[static_cast<std::size_t>(l - 1)])
        seen[static_cast<std::size_t>(l - 1)] = true, out[static_cast<std::size_t>(l - 1)].pixel = {x + roi.x, y + roi.y};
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
    cv::Mat levels, ignored, labels;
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
    auto comps = components(grey, roi, lo, hi, 0, rules_.open_radius_px, labels);
    const Candidate* seed = nullptr;  // the component under the 3×3 pixels around `at`
    for (int dy = -1; dy <= 1 && !seed; ++dy)
      for (int dx = -1; dx <= 1 && !seed; ++dx) {
        const cv::Point p = at + cv::Point(dx, dy) - roi.tl();
        if (cv::Rect(0, 0, labels.cols, labels.rows).contains(p) && labels.at<int>(p) > 0)
          seed = &comps[static_cast<std::size_t>(labels.at<int>(p) - 1)];
      }
    if (!seed) break;
    Candidate c = *seed;
    describe(grey, labels, roi, labels.at<int>(c.pixel - roi.tl()), c);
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
  cv::Mat labels;
  const std::vector<Candidate> found = components(grey, roi, intensity_min, intensity_max, smooth, rules_.open_radius_px, labels);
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
    r = search(grey, around(at, half, grey), at, true);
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
std::string BlobTracker::failure(const Candidate& c, bool check_area) const {
  const ShapeRules& s = rules_.shape;
  if (c.cut) return "cut by the search window (larger than the window reaches)";
  if (c.area_px < s.min_area_px || c.area_px > s.max_area_px)
    return "area " + std::to_string(c.area_px) + " px outside " + std::to_string(s.min_area_px) + "–" + std::to_string(s.max_area_px);
  if (check_area && last_area_px_ > 0 && (c.area_px * s.area_ratio < last_area_px_ || c.area_px > last_area_px_ * s.area_ratio))
    return "area " + std::to_string(c.area_px) + " px, last " + fmt(last_area_px_) + " px (ratio limit " + fmt(s.area_ratio) + ")";
  if (c.fill < s.min_fill) return "fill of its moment ellipse " + fmt(c.fill) + " < " + fmt(s.min_fill) + " (not blob-shaped)";
  if (std::abs(c.level - c.surround) < s.min_contrast)
    return "contrast to its surround " + fmt(std::abs(c.level - c.surround)) + " < " + fmt(s.min_contrast) + " grey levels";
  return {};
}

TrackResult BlobTracker::search(const cv::Mat& grey, cv::Rect roi, const Eigen::Vector2d& at, bool check_area) {
  if (!rules_.bounds_px.empty()) roi &= rules_.bounds_px;
  if (roi.empty()) return {false, {}, "the search window lies outside region_px", false};
  int lo = low_, hi = high_;
  if (rules_.level == Level::Otsu) {
    cv::Mat ignored;
    const int t = static_cast<int>(cv::threshold(grey(roi), ignored, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU));
    lo = bright_ ? t + 1 : 0, hi = bright_ ? 255 : t;
  }
  cv::Mat labels;
  std::vector<Candidate> comps = components(grey, roi, lo, hi, smooth_px_, rules_.open_radius_px, labels);
  std::vector<std::size_t> order(comps.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  auto distance = [&](std::size_t i) { return (comps[i].centroid_px - at).squaredNorm(); };
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return distance(a) < distance(b); });
  std::string nearest_failure;
  for (const std::size_t i : order) {
    Candidate& c = comps[i];
    if (c.area_px < std::min(3, rules_.shape.min_area_px)) continue;  // a noise speck says nothing
    describe(grey, labels, roi, static_cast<int>(i) + 1, c);
    std::string why = failure(c, check_area);
    if (why.empty()) {
      const int label = static_cast<int>(i) + 1;
      auto inComponent = [&](int x, int y) {
        const cv::Point p = cv::Point(x, y) - roi.tl();
        return p.x >= 0 && p.y >= 0 && p.x < labels.cols && p.y < labels.rows && labels.at<int>(p) == label;
      };
      if (auto blob = measureComponent(grey, c.box, c.area_px, c.centroid_px, inComponent, rules_.centre)) {
        accept(c, *blob);
        return {true, *blob, {}, false};
      }
      why = "no sub-pixel centre";
    }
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
