#pragma once
// The sub-pixel centre of a round marker (a disc, or the image of a ball) from its rim: edge
// points found along the pixel rows and columns that cross it, an ellipse fitted to them.
//
// Why not the moments of the blob: a moment weighs every pixel by how much of it the marker
// covers, and a pixel on the rim where the marker, the dark finger and the light table meet holds
// all three, so its grey level cannot say how much is marker. Those few pixels bias the moments
// by ~0.1 px towards the finger. A rim fit simply leaves out the runs whose background is not
// uniform, and an ellipse fitted to part of a rim still has the rim's centre.
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>

namespace rhecs::vision {

struct RimFit {
  Eigen::Vector2d centre_px;  ///< pixel centres at integers
  Eigen::Vector2d semi_axes_px;
  int runs_read = 0;          ///< rows and columns read across the rim
  int runs_used = 0;          ///< of those, the ones whose rim point the final fit kept
};

/// Fits the rim of a marker of colour `level` (grey: first component; BGR: all three) whose
/// centre is near `centre_guess_px` and radius near `radius_guess_px` (within ±1 px).
///
/// The rim is crossed by pixel rows where it runs within 45° of vertical and by pixel columns
/// elsewhere: one run of 9 pixels per row or column, from 3 px inside the guessed rim to 5 px
/// outside. Each pixel is read once, as it is: no interpolation. A run is used only if the two
/// pixels right after its ramp (its background) are flat, of enough contrast and the same as its
/// neighbours' (and, while that leaves enough rim, as most runs'), it
/// shows one clean ramp from marker to background (no third surface) and its neighbours are used
/// too. Its rim lies where the sum of the pixels' coverage (each pixel as a mix of marker and that
/// background) says: area-preserving, and linear in the pixels. An ellipse (a circle if the runs
/// used are too few or too one-sided) is fitted, points more than 2.5 robust σ off a circle
/// dropped first. Nothing if fewer than 8 runs remain or they leave a gap of more than half the
/// rim.
std::optional<RimFit> fitRim(const cv::Mat& image, const Eigen::Vector2d& centre_guess_px, double radius_guess_px,
                             const Eigen::Vector3d& level);

}  // namespace rhecs::vision
