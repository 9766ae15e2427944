#pragma once
// XVision-style edge and corner tracking (Hager & Toyama, CVIU 1998; SPEC §4): a straight edge
// segment is found in a small window aligned with its predicted line; a corner is two segments
// sharing an end point, located at the intersection of the two fitted lines.
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>

namespace rhecs::vision {

struct EdgeSearch {
  double start_px = 3;        ///< the window starts this far from the corner along the edge
  double length_px = 12;      ///< ... and is this long
  double half_width_px = 8;   ///< searched this far either side of the predicted line
  double angle_step_rad = 0.06;  ///< δ: orientations θ − δ, θ, θ + δ are tried
  double min_contrast = 10;   ///< grey levels per pixel of the step, below which the edge is lost
};

/// One edge of a corner: it leaves the corner along `direction` (unit). `polarity` is the sign of
/// the intensity step across it (along the normal, direction rotated +90°), learned on the first
/// detection; 0 until then.
struct Edge {
  Eigen::Vector2d direction{1, 0};
  int polarity = 0;
};

struct Corner {
  Eigen::Vector2d position_px{0, 0};
  Edge edges[2];
};

/// Refines a corner in `grey` from its prediction: each edge's line is searched for, then the
/// corner moves to the lines' intersection. Returns nothing when an edge is not found (lost).
/// The step contrast found (weaker edge) is written to `contrast`.
std::optional<Corner> trackCorner(const cv::Mat& grey, const Corner& predicted, const EdgeSearch& search, double* contrast);

}  // namespace rhecs::vision
