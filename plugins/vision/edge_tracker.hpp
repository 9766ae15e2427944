#pragma once
// XVision-style edge and corner tracking (Hager & Toyama, CVIU 1998; paper §9; domain/README.md §4):
// a straight edge segment is found in a small window aligned with its predicted line; a corner is
// two segments sharing an end point, located at the intersection of the two fitted lines.
//
// Which edges: the two edges of the corner's region (the wedge that `edges[0].direction` and
// `edges[1].direction` span), chosen on the first detection as the steps nearest the prediction
// and then recognised by their polarity and grey levels. On the simulator's box (object_corner)
// the wedge is the front face: the edges are the top-face/front-face boundary and the front face's
// left boundary (front/side face where camera 1 sees the side face, front face/table for camera 2),
// which meet exactly at the projected 3-D corner. The side face's silhouette against the table, a
// stronger step of the same polarity 2–3 px further out, is never taken for the front/side edge,
// nor does it pull its sub-pixel position: see Edge.
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>

namespace rhecs::vision {

struct EdgeSearch {
  double start_px = 3;        ///< the window starts this far from the corner along the edge (clear of the vertex's blur)
  double length_px = 12;      ///< ... and is this long
  double half_width_px = 8;   ///< searched this far either side of the predicted line (≥ the motion per frame)
  double angle_step_rad = 0.06;  ///< δ: an edge's orientation may turn by at most this per refinement pass
  double min_contrast = 10;   ///< grey levels per pixel of the step, below which the edge is lost
};

/// One edge of a corner: it leaves the corner along `direction` (unit). `polarity` is the sign of
/// the intensity step across it (along the normal, direction rotated +90°) and `level_grey` the
/// grey levels either side of it ([0] behind the normal, [1] ahead), learned on the first
/// detection; polarity 0 until then. Later detections look for that step only — between those
/// two levels, each pixel clipped to them — so a neighbouring step of the same polarity beyond
/// one of the levels (the box's silhouette, 200 beyond the side face's 65, next to the 40/65
/// front/side edge) neither is taken for the edge nor pulls its sub-pixel position.
struct Edge {
  Eigen::Vector2d direction{1, 0};
  int polarity = 0;
  double level_grey[2] = {0, 0};
};

struct Corner {
  Eigen::Vector2d position_px{0, 0};
  Edge edges[2];
};

/// Refines a corner in `grey` from its prediction: each edge's line is searched for, then the
/// corner moves to the lines' intersection (repeated until it settles). Returns nothing when an
/// edge is not found (lost): no step of the edge's polarity and contrast in its window, the window
/// leaves the image, the edges are nearly parallel, or the corner would jump beyond the search.
/// The step contrast found (weaker edge) is written to `contrast`.
std::optional<Corner> trackCorner(const cv::Mat& grey, const Corner& predicted, const EdgeSearch& search, double* contrast);

}  // namespace rhecs::vision
