#pragma once
// ViSP's vpDot2 behind a plain interface: ViSP 3.5's headers do not compile as C++20, so they
// stay in visp_dot2.cpp, built as C++17 (only when find_package(VISP) succeeds).
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

class VispDot2Sequence {
 public:
  /// Grey frames of width × height pixels, copied into ViSP images once.
  VispDot2Sequence(const std::vector<const std::uint8_t*>& frames, int width, int height);
  ~VispDot2Sequence();
  /// vpDot2 initialised at (u, v) on the first frame, then tracked through all: its centre of
  /// gravity (u, v) in each frame. `gray_level_precision`: vpDot2's (its grey levels within
  /// that fraction of the clicked pixel's).
  std::vector<std::array<double, 2>> track(double u, double v, double gray_level_precision = 0.95) const;

 private:
  struct Images;
  std::unique_ptr<Images> images_;
};
