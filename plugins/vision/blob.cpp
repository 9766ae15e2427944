#include "blob.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace rhecs::vision {

namespace {
double median(std::vector<std::uint8_t>& v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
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
  if (rules.open_radius_px > 0) {
    const int k = 2 * rules.open_radius_px + 1;
    cv::morphologyEx(mask, mask, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, {k, k}));
  }
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  int best = -1, best_area = 0;
  for (int i = 1; i < n; ++i) {
    const int area = stats.at<int>(i, cv::CC_STAT_AREA);
    if (area < rules.min_area_px || area > rules.max_area_px) continue;
    if (area > best_area) best = i, best_area = area;
  }
  if (best < 0) return std::nullopt;
  const cv::Rect box(stats.at<int>(best, cv::CC_STAT_LEFT), stats.at<int>(best, cv::CC_STAT_TOP),
                     stats.at<int>(best, cv::CC_STAT_WIDTH), stats.at<int>(best, cv::CC_STAT_HEIGHT));
  // Levels: the blob's own (median of its pixels), the background (median of a ring 2–3 px out).
  const cv::Rect inner = (box + cv::Point(roi.x, roi.y)), near = cv::Rect(inner.x - 2, inner.y - 2, inner.width + 4, inner.height + 4) &
                                                               cv::Rect(0, 0, grey.cols, grey.rows),
                 outer = cv::Rect(inner.x - 3, inner.y - 3, inner.width + 6, inner.height + 6) & cv::Rect(0, 0, grey.cols, grey.rows);
  std::vector<std::uint8_t> in_blob, ring;
  for (int y = box.y; y < box.y + box.height; ++y)
    for (int x = box.x; x < box.x + box.width; ++x)
      if (labels.at<int>(y, x) == best) in_blob.push_back(view.at<std::uint8_t>(y, x));
  for (int y = outer.y; y < outer.y + outer.height; ++y)
    for (int x = outer.x; x < outer.x + outer.width; ++x)
      if (!near.contains({x, y})) ring.push_back(grey.at<std::uint8_t>(y, x));
  const double level = median(in_blob), background = median(ring);
  if (std::abs(level - background) < 1) return std::nullopt;
  // Coverage-weighted moments over the blob and its 2-px border. A border pixel's background is
  // read 2.5 px further out along the ray from the blob's centre: the table on one side, the
  // finger's dark link on another — a single background level would misweigh the second.
  const double cx = centroids.at<double>(best, 0) + roi.x, cy = centroids.at<double>(best, 1) + roi.y;
  auto valueAt = [&](double x, double y) {
    const int xi = std::clamp(static_cast<int>(std::lround(x)), 0, grey.cols - 1), yi = std::clamp(static_cast<int>(std::lround(y)), 0, grey.rows - 1);
    return static_cast<double>(grey.at<std::uint8_t>(yi, xi));
  };
  // Only the blob and the ring of pixels touching it can be partly covered by it (its edge is
  // one pixel wide, and a pixel inside the intensity window is in the blob): weigh just those.
  cv::Mat region = cv::Mat::zeros(near.height, near.width, CV_8U);
  for (int y = near.y; y < near.y + near.height; ++y)
    for (int x = near.x; x < near.x + near.width; ++x) {
      const int ly = y - roi.y, lx = x - roi.x;
      if (ly >= 0 && lx >= 0 && ly < labels.rows && lx < labels.cols && labels.at<int>(ly, lx) == best)
        region.at<std::uint8_t>(y - near.y, x - near.x) = 255;
    }
  cv::dilate(region, region, cv::Mat::ones(3, 3, CV_8U));
  double m00 = 0, m10 = 0, m01 = 0;
  for (int y = near.y; y < near.y + near.height; ++y)
    for (int x = near.x; x < near.x + near.width; ++x) {
      if (!region.at<std::uint8_t>(y - near.y, x - near.x)) continue;
      const double v = grey.at<std::uint8_t>(y, x);
      const double dx = x - cx, dy = y - cy, r = std::hypot(dx, dy);
      double b = background;
      if (r > 0.5) b = valueAt(x + 2.5 * dx / r, y + 2.5 * dy / r);
      if (std::abs(level - b) < 8) b = background;  // the sample fell on the blob itself
      const double w = std::clamp((v - b) / (level - b), 0.0, 1.0);
      m00 += w, m10 += w * x, m01 += w * y;
    }
  if (m00 <= 0) return std::nullopt;
  return Blob{{m10 / m00, m01 / m00}, static_cast<double>(best_area), inner};
}

}  // namespace rhecs::vision
