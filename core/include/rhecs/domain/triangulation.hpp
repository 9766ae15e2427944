#pragma once
// Stereo triangulation (paper §5, "stereo correlation", eqs. st1–st2; domain/README.md §3): from
// a point's undistorted sensor coordinates in both cameras to a world point.
#include <Eigen/Core>
#include <optional>
#include <string>

#include "rhecs/domain/camera_model.hpp"
#include "rhecs/domain/stereo_rig.hpp"
#include "rhecs/domain/types.hpp"

namespace rhecs {

struct Triangulated {
  std::optional<Eigen::Vector3d> point_m;  ///< empty when it cannot be computed
  double quality = 0;  ///< midpoint: the gap between the rays (m); optimal: the correction (px)
  std::string reason;  ///< why not, when empty
  bool ok() const { return point_m.has_value(); }
};

/// The paper's method: the midpoint of the shortest segment between the two rays,
/// minimising f(t, t') = |p1 − p2 + t d1 − t' d2|². Parallel rays are an error, not a NaN.
Triangulated triangulateMidpoint(const Ray& ray1, const Ray& ray2);

/// The L2-optimal method (Hartley–Sturm), computed as Lindstrom (CVPR 2010, "Triangulation made
/// easy", niter2): the smallest correction of both points onto their epipolar lines, then the
/// exact intersection of the corrected rays. Inputs are undistorted sensor coordinates (m);
/// the correction is minimised in image-plane units and reported in camera-1 pixels.
Triangulated triangulateOptimal(const StereoRig& rig, const Eigen::Vector2d& undistorted1_m,
                                const Eigen::Vector2d& undistorted2_m);

/// Triangulates every feature seen by both cameras with `method(point) → Triangulated`; the
/// others, and those the method cannot place, are passed on invalid (never as NaN).
template <class Method>
WorldPoints triangulateEach(const SensorFeatures& features, Method&& method) {
  WorldPoints out;
  for (const StereoPoint& p : features.points) {
    WorldPoint w;
    w.name = p.name;
    if (p.bothValid()) {
      const Triangulated t = method(p);
      if (t.ok() && t.point_m->allFinite()) w.position_m = *t.point_m, w.valid = true, w.quality = t.quality;
    }
    out.points.push_back(std::move(w));
  }
  return out;
}

/// E with x1ᵀ E x2 = 0 for normalised image points x = (Xu/f, Yu/f, 1) of camera 1 and 2.
Eigen::Matrix3d essentialMatrix(const StereoRig& rig);

}  // namespace rhecs
