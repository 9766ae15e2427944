#pragma once
// Finding a bright (or dark) blob by its intensity, and its sub-pixel centre. Pure functions on
// cv::Mat headers; the vision stages are thin adapters over them.
#include <opencv2/core.hpp>
#include <optional>

#include "rhecs/domain/types.hpp"

namespace rhecs::vision {

struct BlobRules {
  int intensity_min = 200, intensity_max = 255;  ///< the a-priori intensity window of the marker
  bool otsu = false;                             ///< threshold from the histogram instead (lower bound)
  int min_area_px = 10, max_area_px = 5000;
  int open_radius_px = 0;                        ///< morphological opening, 0: none
};

struct Blob {
  Eigen::Vector2d centre_px;  ///< coverage-weighted centroid (image moments), pixel centres at integers
  double area_px = 0;
  cv::Rect box;
};

/// Wraps an rhecs::Image (grey) in a cv::Mat header, no copy.
inline cv::Mat asMat(const Image& im) {
  return cv::Mat(im.height, im.width, im.channels == 3 ? CV_8UC3 : CV_8UC1, const_cast<std::uint8_t*>(im.pixels.data()));
}

/// The largest blob within `roi` whose pixels lie in the intensity window and whose area obeys
/// the rules. Its centre: intensity moments over the blob and a 2-px border, each pixel weighted
/// by its estimated coverage (I − background) / (blob level − background), background being the
/// median of the border — so partly covered edge pixels count for what they cover.
std::optional<Blob> findBlob(const cv::Mat& grey, const cv::Rect& roi, const BlobRules& rules);

}  // namespace rhecs::vision
