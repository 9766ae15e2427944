#pragma once
// The one conversion between rhecs::Image and cv::Mat, for the plugins that use OpenCV. It lives
// here, not in core: core does not depend on OpenCV.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>

#include "rhecs/domain/types.hpp"

namespace rhecs {

/// A cv::Mat header over im's pixels, no copy: it aliases im.pixels, so it is valid only while im
/// lives and its buffer is not reallocated. OpenCV has no read-only Mat, so the const is the
/// caller's promise not to write through it; clone() it to keep or change the pixels.
inline cv::Mat asMat(const Image& im) {
  return cv::Mat(im.height, im.width, CV_8UC(im.channels), const_cast<std::uint8_t*>(im.pixels.data()));
}

/// As asMat, for writing into im's buffer (a backend decoding in place, say). An OpenCV call that
/// needs another size or type reallocates the Mat instead: compare data with im.pixels.data().
inline cv::Mat asMutableMat(Image& im) { return cv::Mat(im.height, im.width, CV_8UC(im.channels), im.pixels.data()); }

/// A copy of an 8-bit grey or BGR Mat, continuous or not (an ROI, say). Throws
/// std::invalid_argument naming the type for any other: Image holds nothing else.
inline Image toImage(const cv::Mat& m, double stamp_s) {
  if (m.type() != CV_8UC1 && m.type() != CV_8UC3)
    throw std::invalid_argument("toImage: a " + cv::typeToString(m.type()) + " Mat; an Image is 8UC1 (grey) or 8UC3 (BGR)");
  Image im;
  im.width = m.cols, im.height = m.rows, im.channels = m.channels(), im.stamp_s = stamp_s;
  const std::size_t row_bytes = static_cast<std::size_t>(m.cols) * m.channels();
  if (m.isContinuous()) {
    im.pixels.assign(m.data, m.data + row_bytes * m.rows);  // one copy, no zero fill first
  } else {
    im.pixels.resize(row_bytes * m.rows);
    for (int y = 0; y < m.rows; ++y) std::memcpy(im.row(y), m.ptr(y), row_bytes);
  }
  return im;
}

}  // namespace rhecs
