#include "edge_tracker.hpp"

#include <Eigen/Dense>

#include <cmath>
#include <vector>

namespace rhecs::vision {

namespace {

double bilinear(const cv::Mat& g, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= g.cols || y0 + 1 >= g.rows) return NAN;
  const double ax = x - x0, ay = y - y0;
  const std::uint8_t* r0 = g.ptr<std::uint8_t>(y0);
  const std::uint8_t* r1 = g.ptr<std::uint8_t>(y0 + 1);
  return (1 - ay) * ((1 - ax) * r0[x0] + ax * r0[x0 + 1]) + ay * ((1 - ax) * r1[x0] + ax * r1[x0 + 1]);
}

Eigen::Vector2d rotate(const Eigen::Vector2d& v, double a) {
  return {std::cos(a) * v.x() - std::sin(a) * v.y(), std::sin(a) * v.x() + std::cos(a) * v.y()};
}

/// The vertex of the parabola through (−1, a), (0, b), (1, c), as an offset in [−1, 1].
double parabolaPeak(double a, double b, double c) {
  const double d = a - 2 * b + c;
  return std::abs(d) < 1e-12 ? 0.0 : std::clamp(0.5 * (a - c) / d, -1.0, 1.0);
}

struct EdgeFit {
  double offset = 0;    // along the normal, px (sub-pixel)
  double strength = 0;  // |step| per pixel of edge length
  int sign = 0;
};

/// Profile across the line (corner + direction·s + normal·t), summed along s, differentiated
/// (a step-derivative mask [−1 0 1]); the peak of the wanted polarity nearest the prediction.
std::optional<EdgeFit> fitAcross(const cv::Mat& g, const Eigen::Vector2d& corner, const Eigen::Vector2d& dir,
                                 const EdgeSearch& s, int polarity) {
  const Eigen::Vector2d normal(-dir.y(), dir.x());
  const int half = static_cast<int>(std::ceil(s.half_width_px)) + 1, n = 2 * half + 1;
  const int samples = std::max(2, static_cast<int>(std::lround(s.length_px)));
  std::vector<double> profile(n, 0.0);
  for (int k = 0; k < n; ++k) {
    const double t = k - half;
    for (int j = 0; j < samples; ++j) {
      const Eigen::Vector2d p = corner + dir * (s.start_px + j) + normal * t;
      const double v = bilinear(g, p.x(), p.y());
      if (std::isnan(v)) return std::nullopt;  // the window leaves the image
      profile[k] += v;
    }
    profile[k] /= samples;
  }
  std::optional<EdgeFit> best;
  for (int k = 2; k + 2 < n; ++k) {
    const double d = 0.5 * (profile[k + 1] - profile[k - 1]);
    const int sign = d > 0 ? 1 : -1;
    if (polarity != 0 && sign != polarity) continue;
    if (std::abs(d) < s.min_contrast / 2) continue;
    // A local maximum of |d| of that sign.
    const double dl = 0.5 * (profile[k] - profile[k - 2]), dr = 0.5 * (profile[k + 2] - profile[k]);
    if (std::abs(d) < std::abs(dl) * (sign * dl > 0) || std::abs(d) < std::abs(dr) * (sign * dr > 0)) continue;
    // Sub-pixel: the first moment of the forward differences of that sign around the peak. It
    // preserves the profile's area, so it is unbiased for an anti-aliased (box-filtered) step,
    // where a parabola through the derivative peak is biased by the edge's sub-pixel phase.
    double m0 = 0, m1 = 0;
    for (int j = std::max(0, k - 2); j <= std::min(n - 2, k + 1); ++j) {
      const double fd = sign * (profile[j + 1] - profile[j]);
      if (fd <= 0) continue;
      m0 += fd, m1 += fd * (j + 0.5 - half);
    }
    const double t = m0 > 0 ? m1 / m0 : (k - half) + parabolaPeak(sign * dl, sign * d, sign * dr);
    if (std::abs(t) > s.half_width_px) continue;
    // Nearest the prediction wins; a weak wiggle next to a strong edge is not an edge.
    if (!best || std::abs(t) < std::abs(best->offset) - 1.0 || (std::abs(t) < std::abs(best->offset) + 1.0 && std::abs(d) > best->strength))
      best = EdgeFit{t, std::abs(d), sign};
  }
  return best;
}

}  // namespace

std::optional<Corner> trackCorner(const cv::Mat& grey, const Corner& predicted, const EdgeSearch& s, double* contrast) {
  Corner c = predicted;
  double weakest = 1e9;
  for (int pass = 0; pass < 2; ++pass) {  // the second pass starts from the first one's lines
    Eigen::Vector2d point[2], dir[2];
    for (int e = 0; e < 2; ++e) {
      const Edge& edge = c.edges[e];
      // Three orientations about the corner; the orientation by a parabola through their strengths.
      std::optional<EdgeFit> fits[3];
      for (int k = 0; k < 3; ++k) fits[k] = fitAcross(grey, c.position_px, rotate(edge.direction, (k - 1) * s.angle_step_rad), s, edge.polarity);
      if (!fits[1]) return std::nullopt;
      const double strength[3] = {fits[0] ? fits[0]->strength : 0, fits[1]->strength, fits[2] ? fits[2]->strength : 0};
      const double a = (fits[0] && fits[2]) ? parabolaPeak(strength[0], strength[1], strength[2]) : 0.0;
      // The line: the edge point found at the middle of the window for the three orientations,
      // interpolated to the refined orientation.
      const double offset = (fits[0] && fits[2]) ? fits[1]->offset + 0.5 * a * (fits[2]->offset - fits[0]->offset) +
                                                        0.5 * a * a * (fits[0]->offset - 2 * fits[1]->offset + fits[2]->offset)
                                                  : fits[1]->offset;
      dir[e] = rotate(edge.direction, a * s.angle_step_rad);
      const Eigen::Vector2d normal(-dir[e].y(), dir[e].x());
      point[e] = c.position_px + dir[e] * (s.start_px + s.length_px / 2) + normal * offset;
      c.edges[e].direction = dir[e];
      c.edges[e].polarity = fits[1]->sign;
      weakest = std::min(weakest, fits[1]->strength);
    }
    // Intersection of point[0] + u dir[0] and point[1] + v dir[1].
    Eigen::Matrix2d A;
    A << dir[0], -dir[1];
    if (std::abs(A.determinant()) < 0.2) return std::nullopt;  // the edges are (nearly) parallel: no corner
    const Eigen::Vector2d uv = A.inverse() * (point[1] - point[0]);
    const Eigen::Vector2d moved = point[0] + uv[0] * dir[0];
    if ((moved - predicted.position_px).norm() > 2 * s.half_width_px) return std::nullopt;
    c.position_px = moved;
  }
  if (contrast) *contrast = weakest;
  if (weakest < s.min_contrast / 2) return std::nullopt;
  return c;
}

}  // namespace rhecs::vision
