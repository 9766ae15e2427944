#include "visp_dot2.hpp"

#include <algorithm>
#include <visp3/blob/vpDot2.h>
#include <visp3/core/vpImage.h>

struct VispDot2Sequence::Images {
  std::vector<vpImage<unsigned char>> frames;
};

VispDot2Sequence::VispDot2Sequence(const std::vector<const std::uint8_t*>& frames, int width, int height)
    : images_(std::make_unique<Images>()) {
  for (const std::uint8_t* f : frames) {
    images_->frames.emplace_back(static_cast<unsigned>(height), static_cast<unsigned>(width));
    std::copy(f, f + static_cast<std::size_t>(width) * height, images_->frames.back().bitmap);
  }
}

VispDot2Sequence::~VispDot2Sequence() = default;

std::vector<std::array<double, 2>> VispDot2Sequence::track(double u, double v, double gray_level_precision) const {
  vpDot2 dot;
  dot.setGraphics(false);
  // Its grey levels from the clicked pixel: on the rendered ball, within 5 % of it (250 → 237–255),
  // so the table (200) and the box's marker (230) stay out. (The overload taking explicit levels reports "No dot
  // was found" on this ball, even on a synthetic disc.)
  dot.setGrayLevelPrecision(gray_level_precision);
  dot.initTracking(images_->frames[0], vpImagePoint(v, u));
  std::vector<std::array<double, 2>> cogs;
  for (const auto& frame : images_->frames) {
    dot.track(frame);
    cogs.push_back({dot.getCog().get_u(), dot.getCog().get_v()});
  }
  return cogs;
}
