#include "blob.hpp"

#include "component_fill.hpp"
#include "rim_fit.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace rhecs::vision {

namespace {

/// Pixel colour as a vector (grey: one component), for coverage as a projection.
template <int C>
Eigen::Matrix<double, C, 1> pixelAt(const cv::Mat& im, int x, int y) {
  Eigen::Matrix<double, C, 1> v;
  if constexpr (C == 1) v[0] = im.at<std::uint8_t>(y, x);
  else {
    const cv::Vec3b p = im.at<cv::Vec3b>(y, x);
    v << p[0], p[1], p[2];
  }
  return v;
}

template <int C>
Eigen::Matrix<double, C, 1> medianColour(std::vector<Eigen::Matrix<double, C, 1>>& v) {
  Eigen::Matrix<double, C, 1> m;
  thread_local std::vector<double> channel;
  channel.resize(v.size());
  for (int c = 0; c < C; ++c) {
    for (std::size_t i = 0; i < v.size(); ++i) channel[i] = v[i][c];
    std::nth_element(channel.begin(), channel.begin() + static_cast<long>(channel.size() / 2), channel.end());
    m[c] = channel.empty() ? 0 : channel[channel.size() / 2];
  }
  return m;
}

/// One connected component of the mask: where it is, how big, and its plain centroid.
struct Component {
  cv::Rect box;  ///< image coordinates
  int area_px = 0;
  Eigen::Vector2d centroid_px{0, 0};
  std::optional<double> median_grey;  ///< of its pixels, when the search already knows it
};

/// The centroid of the component with its holes filled: its outer contour's area. Where the rim is
/// blurred symmetrically, the region above any threshold between the marker's and the
/// background's grey levels has the marker's centre, whatever the levels inside it.
std::optional<Blob> regionCentre(const Component& comp, const RowSpans& own) {
  const cv::Rect box = comp.box;
  cv::Mat mask(box.height + 2, box.width + 2, CV_8U, cv::Scalar(0));  // a border of one pixel for the contour
  for (int y = box.y; y < box.y + box.height; ++y)
    for (const Span& k : own.row(y)) mask.row(y - box.y + 1).colRange(k.a - box.x + 1, k.b - box.x + 2).setTo(255);
  std::vector<std::vector<cv::Point>> outer;
  cv::findContours(mask.clone(), outer, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  cv::drawContours(mask, outer, -1, cv::Scalar(255), cv::FILLED);
  const cv::Moments m = cv::moments(mask, true);
  if (m.m00 <= 0) return std::nullopt;
  return Blob{{m.m10 / m.m00 + box.x - 1, m.m01 / m.m00 + box.y - 1}, static_cast<double>(comp.area_px), box};
}

/// The first pixel outside the region along the ray from (x, y) in direction (ux, uy), 1 to 6 px
/// out in steps of ½ px (rounded by truncation); none if the ray leaves the image first.
template <int C>
std::optional<Eigen::Matrix<double, C, 1>> backgroundAlongRay(const cv::Mat& image, int x, int y, double ux, double uy,
                                                              const RowSpans& region) {
  for (double t = 1.0; t <= 6.0; t += 0.5) {
    const double fx = x + t * ux + 0.5, fy = y + t * uy + 0.5;  // ≥ 0 until it leaves the image
    if (fx < 0 || fy < 0) break;
    const int bx = static_cast<int>(fx), by = static_cast<int>(fy);
    if (bx >= image.cols || by >= image.rows) break;
    if (region.contains(bx, by)) continue;
    return pixelAt<C>(image, bx, by);
  }
  return std::nullopt;
}

/// The median colour of the pixels 3 px beyond `inner` (the rect widened by 3 px less the rect
/// widened by 2, both clipped to the image): the background for a pixel whose ray from the
/// centre finds none of its own.
template <int C>
Eigen::Matrix<double, C, 1> ringMedian(const cv::Mat& image, const cv::Rect& inner) {
  const cv::Rect frame(0, 0, image.cols, image.rows);
  const cv::Rect near = cv::Rect(inner.x - 2, inner.y - 2, inner.width + 4, inner.height + 4) & frame;
  const cv::Rect outer = cv::Rect(inner.x - 3, inner.y - 3, inner.width + 6, inner.height + 6) & frame;
  thread_local std::vector<Eigen::Matrix<double, C, 1>> ring;
  ring.clear();
  // Its rows above and below near's, and either side of near's.
  for (int y = outer.y; y < outer.y + outer.height; ++y) {
    const bool beside = y >= near.y && y < near.y + near.height;
    for (int x = outer.x; x < outer.x + outer.width; ++x) {
      if (beside && x == near.x) x = near.x + near.width;
      if (x < outer.x + outer.width) ring.push_back(pixelAt<C>(image, x, y));
    }
  }
  return medianColour<C>(ring);
}

/// The centre by moments: each pixel of the component `own` and of the ring touching it is
/// weighted by c = (p − b)·(L − b) / |L − b|², clamped to [0, 1]: L the component's median colour
/// `level`, b the nearest pixel outside that region along the ray from the centroid (the table on
/// one side, the dark finger on another), or the ring's median `background` where that falls on
/// the component itself. A mixed pixel is linear in its coverage, so c is its coverage.
template <int C>
std::optional<Blob> coverageMoments(const cv::Mat& image, const Component& comp, const RowSpans& own,
                                    const Eigen::Matrix<double, C, 1>& level, const Eigen::Matrix<double, C, 1>& background) {
  using Colour = Eigen::Matrix<double, C, 1>;
  const cv::Rect inner = comp.box;
  const cv::Rect near = cv::Rect(inner.x - 2, inner.y - 2, inner.width + 4, inner.height + 4) & cv::Rect(0, 0, image.cols, image.rows);
  const double cx = comp.centroid_px.x(), cy = comp.centroid_px.y();
  // The component and the ring of pixels touching it (its 3×3 dilation over `near`): only they
  // can be partly covered by it. Its 3×3 erosion, the core, has no edge within a pixel: the
  // marker covers it whole, and the ring's median is as good a background there as any.
  static constexpr std::array<int, 3> square{1, 1, 1};
  thread_local RowSpans region, core;  // reused: a component a frame, each its own size
  dilate(own, square, near, region);
  erode3x3(own, {}, core);
  // A pixel's coverage against background b: (p − b)·(L − b) / |L − b|², clamped to [0, 1].
  auto coverage = [&](const Colour& p, const Colour& b) {
    const Colour span = level - b;
    return std::clamp((p - b).dot(span) / span.squaredNorm(), 0.0, 1.0);
  };
  // Against the ring's median (the core, and where the ray finds no other background), grey: once
  // per grey level met, the same arithmetic.
  std::array<double, 256> on_background;
  std::array<bool, 256> known{};
  auto onBackground = [&](std::uint8_t v) {
    if (!known[v]) on_background[v] = coverage(Colour::Constant(v), background), known[v] = true;
    return on_background[v];
  };
  // The weight of a pixel of the rim (not of the core): against the first pixel outside the
  // region along the ray from the centre, where that is not the blob itself.
  auto rimWeight = [&](int x, int y) {
    std::optional<Colour> b;  // none: the ring's median
    const double dx = x - cx, dy = y - cy;
    const double r = std::sqrt(dx * dx + dy * dy);
    if (r > 0.5) b = backgroundAlongRay<C>(image, x, y, dx / r, dy / r, region);
    if (b && (level - *b).norm() < 8) b.reset();  // the sample fell on the blob itself
    if constexpr (C == 1) return b ? coverage(pixelAt<C>(image, x, y), *b) : onBackground(image.at<std::uint8_t>(y, x));
    else return coverage(pixelAt<C>(image, x, y), b ? *b : background);
  };
  auto coreWeight = [&](int x, int y) {
    if constexpr (C == 1) return onBackground(image.at<std::uint8_t>(y, x));
    else return coverage(pixelAt<C>(image, x, y), background);
  };
  // In raster order, the rim's pixels and the core's as they come (the sums' order is the result's).
  double m00 = 0, m10 = 0, m01 = 0;
  for (int y = near.y; y < near.y + near.height; ++y) {
    const std::span<const Span> core_row = core.row(y);
    std::size_t c = 0;  // the first of the row's core spans that does not end before x
    for (const Span& k : region.row(y))
      for (int x = k.a; x <= k.b;) {
        while (c < core_row.size() && core_row[c].b < x) ++c;
        const bool in_core = c < core_row.size() && core_row[c].a <= x;
        // The run of x's pixels of the same kind within this span of the region.
        const int end = in_core ? std::min(k.b, core_row[c].b) : c < core_row.size() ? std::min(k.b, core_row[c].a - 1) : k.b;
        for (; x <= end; ++x) {
          const double w = in_core ? coreWeight(x, y) : rimWeight(x, y);
          m00 += w, m10 += w * x, m01 += w * y;
        }
      }
  }
  if (m00 <= 0) return std::nullopt;
  return Blob{{m10 / m00, m01 / m00}, static_cast<double>(comp.area_px), inner};
}

/// The component's sub-pixel centre: by its rim (rim_fit.hpp), its filled region, or its
/// coverage-weighted moments (coverageMoments). `make_pixels()` gives the component's pixels
/// (const RowSpans&), asked for only where they are read: a rim fit that succeeds needs only the
/// centroid and area.
template <int C, class Pixels>
std::optional<Blob> measure(const cv::Mat& image, const Component& comp, Pixels&& make_pixels, CentreMethod method) {
  const RowSpans* made = nullptr;
  auto pixels = [&]() -> const RowSpans& { return made ? *made : *(made = &make_pixels()); };
  using Colour = Eigen::Matrix<double, C, 1>;
  const cv::Rect inner = comp.box;
  thread_local std::vector<Colour> blob_pixels;
  blob_pixels.clear();
  Colour level;
  if constexpr (C == 1)
    if (comp.median_grey) level[0] = *comp.median_grey;
  if (C > 1 || !comp.median_grey) {
    for (int y = inner.y; y < inner.y + inner.height; ++y)
      for (const Span& k : pixels().row(y))
        for (int x = k.a; x <= k.b; ++x) blob_pixels.push_back(pixelAt<C>(image, x, y));
    level = medianColour<C>(blob_pixels);
  }
  const double cx = comp.centroid_px.x(), cy = comp.centroid_px.y();
  if (method == CentreMethod::Region) return regionCentre(comp, pixels());
  if (method == CentreMethod::RimFit) {
    // The component holds the pixels more than (threshold) covered: its radius is a little
    // under the rim's, which fitRim's search range absorbs.
    Eigen::Vector3d level3 = Eigen::Vector3d::Zero();
    level3.head<C>() = level;
    const auto rim = fitRim(image, {cx, cy}, std::sqrt(comp.area_px / std::numbers::pi) + 0.3, level3);
    if (rim) return Blob{rim->centre_px, static_cast<double>(comp.area_px), inner};
    // Too little clean rim (the marker half hidden, or crowded by other edges): the moments
    // below still give a centre, if a less accurate one.
  }
  const Colour background = ringMedian<C>(image, inner);
  if ((level - background).norm() < 1) return std::nullopt;
  return coverageMoments<C>(image, comp, pixels(), level, background);
}

/// The component's runs, in the thread's scratch set (valid until the next call).
const RowSpans& filledSpans(const ComponentFill& fill, const FilledComponent& c) {
  thread_local RowSpans own;
  fill.spans(c, own);
  return own;
}

/// From a 0/255 mask over `roi` (OpenCV's components): the component within the area limits
/// that the rules pick, opened first if asked, and its centre.
template <int C>
std::optional<Blob> blobFromMask(const cv::Mat& image, cv::Mat& mask, const cv::Rect& roi, const ComponentRules& rules,
                                 const std::optional<Eigen::Vector2d>& near) {
  if (rules.open_radius_px > 0) {
    const int k = 2 * rules.open_radius_px + 1;
    cv::morphologyEx(mask, mask, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, {k, k}));
  }
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  int best = -1, best_area = 0;
  auto centroid = [&](int i) { return Eigen::Vector2d(centroids.at<double>(i, 0), centroids.at<double>(i, 1)); };
  auto withinLimits = [&](int i) {
    const int area = stats.at<int>(i, cv::CC_STAT_AREA);
    return area >= rules.min_area_px && area <= rules.max_area_px;
  };
  if (near) {  // the component under `near` first
    const cv::Point at(static_cast<int>(std::lround(near->x())) - roi.x, static_cast<int>(std::lround(near->y())) - roi.y);
    if (cv::Rect(0, 0, labels.cols, labels.rows).contains(at) && labels.at<int>(at) > 0 && withinLimits(labels.at<int>(at)))
      best = labels.at<int>(at), best_area = stats.at<int>(best, cv::CC_STAT_AREA);
  }
  const bool chosen = best >= 0;
  for (int i = 1; i < n && !chosen; ++i)
    if (withinLimits(i) && (best < 0 || betterPick(rules.pick, stats.at<int>(i, cv::CC_STAT_AREA), centroid(i), best_area, centroid(best))))
      best = i, best_area = stats.at<int>(i, cv::CC_STAT_AREA);
  if (best < 0) return std::nullopt;
  Component comp;
  comp.box = cv::Rect(stats.at<int>(best, cv::CC_STAT_LEFT) + roi.x, stats.at<int>(best, cv::CC_STAT_TOP) + roi.y,
                      stats.at<int>(best, cv::CC_STAT_WIDTH), stats.at<int>(best, cv::CC_STAT_HEIGHT));
  comp.area_px = best_area;
  comp.centroid_px = {centroids.at<double>(best, 0) + roi.x, centroids.at<double>(best, 1) + roi.y};
  const RowSpans own = RowSpans::of(comp.box, [&](int x, int y) { return labels.at<int>(y - roi.y, x - roi.x) == best; });
  return measure<C>(image, comp, [&]() -> const RowSpans& { return own; }, rules.centre);
}

/// The grey fast path: the 8-connected component of pixels in [lo, hi] within `roi` that the
/// rules pick, flood-filled from the component under `near` or from a grid of seeds
/// (component_fill.hpp).
std::optional<FilledComponent> pickComponent(ComponentFill& fill, const cv::Mat& grey, const cv::Rect& roi, int lo, int hi,
                                             const ComponentRules& rules, const std::optional<cv::Point>& near) {
  const cv::Mat view = grey(roi);
  fill.begin(grey.size());
  auto withinLimits = [&](const FilledComponent& c) { return c.area_px >= rules.min_area_px && c.area_px <= rules.max_area_px; };
  if (near && fill.isSeed(view, roi, lo, hi, near->x, near->y)) {
    FilledComponent c = fill.fill(view, roi, grey.size(), lo, hi, near->x, near->y);
    if (withinLimits(c)) return c;
  }
  std::optional<FilledComponent> best;
  for (FilledComponent& c : fill.all(view, roi, grey.size(), lo, hi, gridStepFor(rules.min_area_px)))
    if (withinLimits(c) && (!best || betterPick(rules.pick, c.area_px, c.centroid_px, best->area_px, best->centroid_px)))
      best = c;
  return best;
}

}  // namespace

std::optional<Blob> findBlob(const cv::Mat& grey, const cv::Rect& roi_in, const BlobRules& rules,
                             const std::optional<Eigen::Vector2d>& near) {
  const cv::Rect roi = roi_in & cv::Rect(0, 0, grey.cols, grey.rows);
  if (roi.area() == 0) return std::nullopt;
  const cv::Mat view = grey(roi);
  int lo = rules.intensity_min;
  if (rules.otsu) {
    cv::Mat ignored;
    lo = static_cast<int>(cv::threshold(view, ignored, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU)) + 1;
  }
  const ComponentRules& c = rules.component;
  if (c.open_radius_px > 0) {  // opening needs the whole mask: OpenCV's path
    cv::Mat mask;
    cv::inRange(view, cv::Scalar(lo), cv::Scalar(rules.intensity_max), mask);
    return blobFromMask<1>(grey, mask, roi, c, near);
  }
  thread_local ComponentFill fill;
  std::optional<cv::Point> near_px;
  if (near) near_px = cv::Point(static_cast<int>(std::lround(near->x())), static_cast<int>(std::lround(near->y())));
  const auto found = pickComponent(fill, grey, roi, lo, rules.intensity_max, c, near_px);
  if (!found) return std::nullopt;
  Component comp;
  comp.box = found->box, comp.area_px = found->area_px, comp.centroid_px = found->centroid_px, comp.median_grey = found->median_level;
  return measure<1>(grey, comp, [&]() -> const RowSpans& { return filledSpans(fill, *found); }, c.centre);
}

std::optional<Blob> measureFilled(const cv::Mat& grey, const FilledComponent& c, const RowSpans& own, CentreMethod method,
                                  bool raw_levels) {
  Component comp;
  comp.box = c.box, comp.area_px = c.area_px, comp.centroid_px = c.centroid_px;
  if (raw_levels) comp.median_grey = c.median_level;
  return measure<1>(grey, comp, [&]() -> const RowSpans& { return own; }, method);
}

std::optional<Blob> findColourBlob(const cv::Mat& bgr, const cv::Rect& roi_in, const ColourRules& r,
                                   const std::optional<Eigen::Vector2d>& near) {
  const cv::Rect roi = roi_in & cv::Rect(0, 0, bgr.cols, bgr.rows);
  if (roi.area() == 0) return std::nullopt;
  cv::Mat hsv, mask;
  cv::cvtColor(bgr(roi), hsv, cv::COLOR_BGR2HSV);
  if (r.hue_min <= r.hue_max) {
    cv::inRange(hsv, cv::Scalar(r.hue_min, r.saturation_min, r.value_min), cv::Scalar(r.hue_max, r.saturation_max, r.value_max), mask);
  } else {  // wraps through 180 → 0
    cv::Mat a, b;
    cv::inRange(hsv, cv::Scalar(r.hue_min, r.saturation_min, r.value_min), cv::Scalar(180, r.saturation_max, r.value_max), a);
    cv::inRange(hsv, cv::Scalar(0, r.saturation_min, r.value_min), cv::Scalar(r.hue_max, r.saturation_max, r.value_max), b);
    mask = a | b;
  }
  return blobFromMask<3>(bgr, mask, roi, r.component, near);
}

}  // namespace rhecs::vision
