#include "blob.hpp"

#include <algorithm>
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
  // Coverage-weighted moments over the blob and its 2-px border.
  double m00 = 0, m10 = 0, m01 = 0;
  for (int y = near.y; y < near.y + near.height; ++y)
    for (int x = near.x; x < near.x + near.width; ++x) {
      const double w = std::clamp((grey.at<std::uint8_t>(y, x) - background) / (level - background), 0.0, 1.0);
      m00 += w, m10 += w * x, m01 += w * y;
    }
  if (m00 <= 0) return std::nullopt;
  return Blob{{m10 / m00, m01 / m00}, static_cast<double>(best_area), inner};
}

}  // namespace rhecs::vision
