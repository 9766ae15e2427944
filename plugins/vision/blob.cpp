#include "blob.hpp"

#include "rim_fit.hpp"

#include <algorithm>
#include <cmath>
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
  std::vector<double> channel(v.size());
  for (int c = 0; c < C; ++c) {
    for (std::size_t i = 0; i < v.size(); ++i) channel[i] = v[i][c];
    std::nth_element(channel.begin(), channel.begin() + static_cast<long>(channel.size() / 2), channel.end());
    m[c] = channel.empty() ? 0 : channel[channel.size() / 2];
  }
  return m;
}

/// From a mask over `roi`: the largest component within the area limits, and its
/// coverage-weighted centre. Each pixel of the component and of the ring touching it is weighted
/// by c = (p − b)·(L − b) / |L − b|², clamped to [0, 1]: L the component's median colour, b the
/// background read 2.5 px further out along the ray from the component's centre (the table on one
/// side, the dark finger on another), or the surrounding ring's median where that falls on the
/// component itself. A mixed pixel is linear in its coverage, so c is its coverage.
template <int C>
std::optional<Blob> blobFromMask(const cv::Mat& image, cv::Mat& mask, const cv::Rect& roi, const ComponentRules& rules) {
  using Colour = Eigen::Matrix<double, C, 1>;
  const int min_area = rules.min_area_px, max_area = rules.max_area_px;
  if (rules.open_radius_px > 0) {
    const int k = 2 * rules.open_radius_px + 1;
    cv::morphologyEx(mask, mask, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, {k, k}));
  }
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  int best = -1, best_area = 0;
  for (int i = 1; i < n; ++i) {
    const int area = stats.at<int>(i, cv::CC_STAT_AREA);
    if (area >= min_area && area <= max_area && area > best_area) best = i, best_area = area;
  }
  if (best < 0) return std::nullopt;
  const cv::Rect frame(0, 0, image.cols, image.rows);
  const cv::Rect inner(stats.at<int>(best, cv::CC_STAT_LEFT) + roi.x, stats.at<int>(best, cv::CC_STAT_TOP) + roi.y,
                       stats.at<int>(best, cv::CC_STAT_WIDTH), stats.at<int>(best, cv::CC_STAT_HEIGHT));
  const cv::Rect near = cv::Rect(inner.x - 2, inner.y - 2, inner.width + 4, inner.height + 4) & frame;
  const cv::Rect outer = cv::Rect(inner.x - 3, inner.y - 3, inner.width + 6, inner.height + 6) & frame;
  auto inBlob = [&](int x, int y) {
    const int lx = x - roi.x, ly = y - roi.y;
    return lx >= 0 && ly >= 0 && lx < labels.cols && ly < labels.rows && labels.at<int>(ly, lx) == best;
  };
  std::vector<Colour> blob_pixels, ring;
  for (int y = inner.y; y < inner.y + inner.height; ++y)
    for (int x = inner.x; x < inner.x + inner.width; ++x)
      if (inBlob(x, y)) blob_pixels.push_back(pixelAt<C>(image, x, y));
  for (int y = outer.y; y < outer.y + outer.height; ++y)
    for (int x = outer.x; x < outer.x + outer.width; ++x)
      if (!near.contains({x, y})) ring.push_back(pixelAt<C>(image, x, y));
  const Colour level = medianColour<C>(blob_pixels), background = medianColour<C>(ring);
  if ((level - background).norm() < 1) return std::nullopt;
  const double cx = centroids.at<double>(best, 0) + roi.x, cy = centroids.at<double>(best, 1) + roi.y;
  if (rules.centre == CentreMethod::RimFit) {
    // The component holds the pixels more than (threshold) covered: its radius is a little
    // under the rim's, which fitRim's search range absorbs.
    Eigen::Vector3d level3 = Eigen::Vector3d::Zero();
    level3.head<C>() = level;
    const auto rim = fitRim(image, {cx, cy}, std::sqrt(best_area / std::numbers::pi) + 0.3, level3);
    if (rim) return Blob{rim->centre_px, static_cast<double>(best_area), inner};
    // Too little clean rim (the marker half hidden, or crowded by other edges): the moments
    // below still give a centre, if a less accurate one.
  }
  // The component and the ring of pixels touching it: only they can be partly covered by it.
  cv::Mat region = cv::Mat::zeros(near.height, near.width, CV_8U);
  for (int y = near.y; y < near.y + near.height; ++y)
    for (int x = near.x; x < near.x + near.width; ++x)
      if (inBlob(x, y)) region.at<std::uint8_t>(y - near.y, x - near.x) = 255;
  cv::dilate(region, region, cv::Mat::ones(3, 3, CV_8U));
  double m00 = 0, m10 = 0, m01 = 0;
  for (int y = near.y; y < near.y + near.height; ++y)
    for (int x = near.x; x < near.x + near.width; ++x) {
      if (!region.at<std::uint8_t>(y - near.y, x - near.x)) continue;
      const double dx = x - cx, dy = y - cy, r = std::hypot(dx, dy);
      Colour b = background;
      if (r > 0.5) {
        // The nearest pixel outside the region along the ray from the centre: the most local
        // pure background (the table on one side, the dark finger on another).
        for (double t = 1.0; t <= 6.0; t += 0.5) {
          const int bx = static_cast<int>(std::lround(x + t * dx / r)), by = static_cast<int>(std::lround(y + t * dy / r));
          if (bx < 0 || by < 0 || bx >= image.cols || by >= image.rows) break;
          const int rx = bx - near.x, ry = by - near.y;
          if (rx >= 0 && ry >= 0 && rx < near.width && ry < near.height && region.at<std::uint8_t>(ry, rx)) continue;
          b = pixelAt<C>(image, bx, by);
          break;
        }
      }
      if ((level - b).norm() < 8) b = background;  // the sample fell on the blob itself
      const Colour span = level - b;
      const double w = std::clamp((pixelAt<C>(image, x, y) - b).dot(span) / span.squaredNorm(), 0.0, 1.0);
      m00 += w, m10 += w * x, m01 += w * y;
    }
  if (m00 <= 0) return std::nullopt;
  return Blob{{m10 / m00, m01 / m00}, static_cast<double>(best_area), inner};
}

}  // namespace

std::optional<Blob> findBlob(const cv::Mat& grey, const cv::Rect& roi_in, const BlobRules& rules) {
  const cv::Rect roi = roi_in & cv::Rect(0, 0, grey.cols, grey.rows);
  if (roi.area() == 0) return std::nullopt;
  const cv::Mat view = grey(roi);
  cv::Mat mask;
  int lo = rules.intensity_min;
  if (rules.otsu) lo = static_cast<int>(cv::threshold(view, mask, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU)) + 1;
  cv::inRange(view, cv::Scalar(lo), cv::Scalar(rules.intensity_max), mask);
  return blobFromMask<1>(grey, mask, roi, rules.component);
}

std::optional<Blob> findColourBlob(const cv::Mat& bgr, const cv::Rect& roi_in, const ColourRules& r) {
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
  return blobFromMask<3>(bgr, mask, roi, r.component);
}

}  // namespace rhecs::vision
