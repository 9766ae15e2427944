#pragma once
// The sub-pixel centre of a round marker (a disc, or the image of a ball) from its rim: edge
// points found along rays from a first guess, an ellipse fitted to them.
//
// Why not the moments of the blob: a moment weighs every pixel by how much of it the marker
// covers, and a pixel on the rim where the marker, the dark finger and the light table meet holds
// all three, so its grey level cannot say how much is marker. Those few pixels bias the moments
// by ~0.1 px towards the finger. A rim fit simply leaves out the rays whose background is not
// uniform, and an ellipse fitted to part of a rim still has the rim's centre.
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>

namespace rhecs::vision {

struct RimFit {
  Eigen::Vector2d centre_px;  ///< pixel centres at integers
  Eigen::Vector2d semi_axes_px;
  int rays_used = 0;          ///< of kRimRays
  double rms_residual_px = 0;
};

inline constexpr int kRimRays = 48;

/// Fits the rim of a marker of colour `level` (grey: first component; BGR: all three) whose
/// centre is near `centre_guess_px` and radius near `radius_guess_px` (within ±1 px). Along each
/// ray the background is read 2–4 px beyond the guessed rim; a ray is used only if that background
/// is flat, of enough contrast and the same as its neighbours', and the profile is one clean ramp
/// from marker to background (no third surface), and its neighbours are used too. Its rim lies at
/// the integral of the coverage (the pixel's colour as a mix of marker and that background,
/// bilinearly interpolated) along the ray. An ellipse (a circle if the rays used are too few or
/// too one-sided) is fitted, rays more than 2.5 robust σ off a circle dropped first.
/// Nothing if fewer than 8 rays remain or they leave a gap of more than half the rim.
std::optional<RimFit> fitRim(const cv::Mat& image, const Eigen::Vector2d& centre_guess_px, double radius_guess_px,
                             const Eigen::Vector3d& level);

}  // namespace rhecs::vision
