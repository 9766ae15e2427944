#include "rim_fit.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <vector>

namespace rhecs::vision {

namespace {

template <int C>
using Colour = Eigen::Matrix<double, C, 1>;

struct Conic {
  // a x² + b xy + c y² + d x + e y + f = 0, in coordinates relative to the guess.
  double a = 1, b = 0, c = 1, d = 0, e = 0, f = -1;
  Eigen::Vector2d centre() const {
    Eigen::Matrix2d m;
    m << 2 * a, b, b, 2 * c;
    return m.inverse() * Eigen::Vector2d(-d, -e);
  }
  bool isEllipse() const { return 4 * a * c - b * b > 1e-9 * (a * a + c * c); }
  /// Distance of p from the curve, to first order: F(p) / |∇F(p)|.
  double distance(const Eigen::Vector2d& p) const {
    const double x = p.x(), y = p.y();
    const double F = a * x * x + b * x * y + c * y * y + d * x + e * y + f;
    const Eigen::Vector2d g(2 * a * x + b * y + d, b * x + 2 * c * y + e);
    return F / std::max(g.norm(), 1e-12);
  }
  Eigen::Vector2d semiAxes() const {
    Eigen::Matrix2d m;
    m << a, b / 2, b / 2, c;
    const Eigen::Vector2d o = centre();
    const double k = -(a * o.x() * o.x() + b * o.x() * o.y() + c * o.y() * o.y() + d * o.x() + e * o.y() + f);
    const Eigen::Vector2d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(m).eigenvalues();
    return {std::sqrt(std::max(k / ev[1], 0.0)), std::sqrt(std::max(k / ev[0], 0.0))};
  }
};

/// Least-squares conic through the points: an ellipse normalised by a + c = 1 (which does not
/// depend on the rotation of the axes), or a circle (a = c = 1, b = 0). Solved by the normal
/// equations of fixed size, on coordinates divided by their RMS radius so that x², x and 1 are
/// of one order: at most 48 points, and this runs three times per marker per frame.
std::optional<Conic> fitConic(const std::vector<Eigen::Vector2d>& p, bool ellipse) {
  double r2 = 0;
  for (const auto& q : p) r2 += q.squaredNorm();
  const double scale = std::sqrt(r2 / static_cast<double>(p.size()));
  if (!(scale > 0)) return std::nullopt;
  Conic k;
  if (ellipse) {
    Eigen::Matrix<double, 5, 5> AtA = Eigen::Matrix<double, 5, 5>::Zero();
    Eigen::Matrix<double, 5, 1> Atb = Eigen::Matrix<double, 5, 1>::Zero();
    for (const auto& q : p) {
      const double x = q.x() / scale, y = q.y() / scale;
      const Eigen::Matrix<double, 5, 1> row(x * x - y * y, x * y, x, y, 1);
      AtA.selfadjointView<Eigen::Lower>().rankUpdate(row);
      Atb += row * (-y * y);
    }
    const Eigen::Matrix<double, 5, 1> s = AtA.selfadjointView<Eigen::Lower>().ldlt().solve(Atb);
    // Back to pixels: x = scale · x' multiplies the linear terms by scale, the constant by scale².
    k = Conic{s[0], s[1], 1 - s[0], s[2] * scale, s[3] * scale, s[4] * scale * scale};
    if (!k.isEllipse()) return std::nullopt;
  } else {
    Eigen::Matrix3d AtA = Eigen::Matrix3d::Zero();
    Eigen::Vector3d Atb = Eigen::Vector3d::Zero();
    for (const auto& q : p) {
      const Eigen::Vector3d row(q.x() / scale, q.y() / scale, 1);
      AtA.selfadjointView<Eigen::Lower>().rankUpdate(row);
      Atb += row * (-(q / scale).squaredNorm());
    }
    const Eigen::Vector3d s = AtA.selfadjointView<Eigen::Lower>().ldlt().solve(Atb);
    k = Conic{1, 0, 1, s[0] * scale, s[1] * scale, s[2] * scale * scale};
  }
  if (!k.centre().allFinite()) return std::nullopt;
  return k;
}

/// The largest angular gap between the rays used, rad.
double largestGap(std::vector<double> angles) {
  std::sort(angles.begin(), angles.end());
  double gap = 2 * std::numbers::pi - (angles.back() - angles.front());
  for (std::size_t i = 1; i < angles.size(); ++i) gap = std::max(gap, angles[i] - angles[i - 1]);
  return gap;
}

/// How far from its mean a flat background may stray (noise, shading), grey levels.
double flatTolerance(double contrast) { return std::max(8.0, 0.12 * contrast); }

// Each ray is sampled every kStep px from 2 px inside the guessed rim to 4 px outside it; its
// background is read over the last 2 px. The guess is good to ±1 px, the anti-aliased ramp is
// ±1 px wide after interpolation: the ramp always lies in front of the background samples.
constexpr double kStep = 0.25;
constexpr double kInside = 2.0, kBackground0 = 2.0, kBackground1 = 4.0;
constexpr int kSamples = static_cast<int>((kInside + kBackground1) / kStep) + 1;
constexpr int kFirstBackground = static_cast<int>((kInside + kBackground0) / kStep);

template <int C>
struct RayProfile {
  std::array<Colour<C>, kSamples> colour;
  Colour<C> background;
  bool usable = false;  ///< inside the image, with a flat background of enough contrast
};

template <int C>
RayProfile<C> readRay(const cv::Mat& image, const Eigen::Vector2d& c0, double t_in, const Eigen::Vector2d& dir,
                      const Colour<C>& level) {
  RayProfile<C> ray;
  // The ray is a straight segment: inside the image (with the pixel right of and below each
  // sample) if both its ends are.
  const Eigen::Vector2d first = c0 + t_in * dir, last = c0 + (t_in + (kSamples - 1) * kStep) * dir;
  auto inside = [&](const Eigen::Vector2d& q) {
    return q.x() >= 0 && q.y() >= 0 && q.x() < image.cols - 1.001 && q.y() < image.rows - 1.001;
  };
  if (!inside(first) || !inside(last)) return ray;
  // Bilinear samples in 16.16 fixed point stepped along the ray, weights to 1/4096 px. Integer
  // arithmetic: this is the rim fit's innermost loop, and converting and flooring doubles was
  // most of its cost.
  constexpr int kOne = 1 << 16;
  int x = static_cast<int>(first.x() * kOne + 0.5), y = static_cast<int>(first.y() * kOne + 0.5);
  const int step_x = static_cast<int>(std::lround(kStep * dir.x() * kOne)), step_y = static_cast<int>(std::lround(kStep * dir.y() * kOne));
  const std::size_t row_step = image.step1();
  const std::uint8_t* base = image.ptr<std::uint8_t>(0);
  for (int j = 0; j < kSamples; ++j, x += step_x, y += step_y) {
    const int fx = (x >> 4) & 4095, fy = (y >> 4) & 4095;
    const std::uint8_t* p0 = base + static_cast<std::size_t>(y >> 16) * row_step + C * (x >> 16);
    const std::uint8_t* p1 = p0 + row_step;
    for (int c = 0; c < C; ++c) {
      const std::int64_t top = p0[c] * (4096 - fx) + p0[C + c] * fx, bottom = p1[c] * (4096 - fx) + p1[C + c] * fx;
      ray.colour[j][c] = static_cast<double>(top * (4096 - fy) + bottom * fy) * (1.0 / (4096.0 * 4096.0));
    }
  }
  ray.background = Colour<C>::Zero();
  for (int j = kFirstBackground; j < kSamples; ++j) ray.background += ray.colour[j];
  ray.background /= kSamples - kFirstBackground;
  const double contrast = (level - ray.background).norm();
  ray.usable = contrast >= 20;
  for (int j = kFirstBackground; j < kSamples && ray.usable; ++j)
    ray.usable = (ray.colour[j] - ray.background).norm() <= flatTolerance(contrast);
  return ray;
}

/// The rim's distance from the ray's start, or nothing when the ray does not cross one clean
/// edge from the marker to its background.
template <int C>
std::optional<double> rimAlong(const RayProfile<C>& ray, const Colour<C>& level) {
  const Colour<C> span = level - ray.background;
  const double contrast = span.norm(), tolerance = flatTolerance(contrast) / contrast;
  std::array<double, kSamples> coverage;  // the pixel as a mix of marker (1) and background (0)
  for (int j = 0; j < kSamples; ++j) {
    const Colour<C> p = ray.colour[j] - ray.background;
    coverage[j] = p.dot(span) / (contrast * contrast);
    // In colour a pixel may project onto the marker–background line without being a mix of the
    // two (the table seen between a red ball and a dark finger looks 80 % red in that projection):
    // every sample must lie on the line.
    if constexpr (C > 1)
      if ((p - coverage[j] * span).norm() > flatTolerance(contrast)) return std::nullopt;
  }
  // The last crossing of coverage ½ before the background: where the rim is, roughly.
  double t_half = -1;
  for (int j = kFirstBackground - 1; j > 0 && t_half < 0; --j)
    if (coverage[j - 1] >= 0.5 && coverage[j] < 0.5)
      t_half = (j - 1 + (coverage[j - 1] - 0.5) / (coverage[j - 1] - coverage[j])) * kStep;
  if (t_half < 0) return std::nullopt;
  // A clean rim: marker inside, the ray's background outside, right up to the anti-aliased ramp
  // (1 px inside the ½ point, 1.25 px outside). A third surface touching the rim (a far edge, the
  // finger) shows as a dip or a bump there; a strip of table between the ball and the finger,
  // lighter than the finger, moves the ½ point out to the finger and shows as coverage short of 1
  // within a pixel inside it ...
  double ramp_begin = 1e9, ramp_end = -1e9;
  for (int j = 0; j < kSamples; ++j) {
    const double t = j * kStep, c = coverage[j];
    const bool clean = t <= t_half - 1.0 ? c >= 1 - tolerance
                       : t >= t_half + 1.25 ? std::abs(c) <= tolerance
                                            : c >= -tolerance && c <= 1 + tolerance;
    if (!clean) return std::nullopt;
    if (c > 0.2 && c < 0.8) ramp_begin = std::min(ramp_begin, t), ramp_end = std::max(ramp_end, t);
  }
  // ... and one ramp, not two: a strip of a third surface between marker and background (the
  // table's edge seen just past the rim, the table between the ball and the finger) shows as a
  // plateau of partial coverage: wide, or flat over 0.75 px where a clean ramp falls by ≥ 0.35.
  if (ramp_end - ramp_begin > 1.5) return std::nullopt;
  for (int j = 0; j + 3 < kSamples; ++j) {
    const auto [lo, hi] = std::minmax({coverage[j], coverage[j + 1], coverage[j + 2], coverage[j + 3]});
    if (lo > 0.1 && hi < 0.9 && hi - lo < 0.07) return std::nullopt;
  }
  // The rim's distance: the integral of the coverage along the ray (trapezoid rule). It preserves
  // area, so unlike the ½ crossing of the interpolated profile it does not depend on where the
  // edge falls between pixel centres; and it is linear in the pixels.
  double area = 0;
  for (int j = 0; j + 1 < kSamples; ++j) area += 0.5 * (coverage[j] + coverage[j + 1]) * kStep;
  return area;
}

/// A conic through the rim points, robustly: two rounds judge outliers against a circle (stiff:
/// a few bad rays cannot bend it their way) and drop those over 2.5 robust σ; the final fit is an
/// ellipse when enough rays spread round the rim allow its five parameters (off the optical axis
/// a ball's image is elongated radially by 1/cos of the angle off the axis).
std::optional<Conic> fitRobust(const std::vector<Eigen::Vector2d>& points, const std::vector<double>& angles,
                               std::vector<Eigen::Vector2d>& kept) {
  kept = points;
  std::vector<double> kept_angles = angles, residual(points.size());
  for (int round = 0; round < 3; ++round) {
    if (kept.size() < 8 || largestGap(kept_angles) > std::numbers::pi) return std::nullopt;
    const bool ellipse = round == 2 && kept.size() >= 20 && largestGap(kept_angles) < 0.85 * std::numbers::pi;
    std::optional<Conic> conic = fitConic(kept, ellipse);
    if (!conic && ellipse) conic = fitConic(kept, false);
    if (!conic || round == 2) return conic;
    for (std::size_t i = 0; i < points.size(); ++i) residual[i] = std::abs(conic->distance(points[i]));
    std::vector<double> sorted(residual);
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
    const double limit = std::max(0.045, 2.5 * 1.4826 * sorted[sorted.size() / 2]);
    kept.clear(), kept_angles.clear();
    for (std::size_t i = 0; i < points.size(); ++i)
      if (residual[i] <= limit) kept.push_back(points[i]), kept_angles.push_back(angles[i]);
  }
  return std::nullopt;
}

template <int C>
std::optional<RimFit> fit(const cv::Mat& image, const Eigen::Vector2d& c0, double r0, const Colour<C>& level) {
  static const std::array<Eigen::Vector2d, kRimRays> directions = [] {
    std::array<Eigen::Vector2d, kRimRays> d;
    for (int k = 0; k < kRimRays; ++k) {
      const double phi = 2 * std::numbers::pi * (k + 0.5) / kRimRays;
      d[k] = {std::cos(phi), std::sin(phi)};
    }
    return d;
  }();
  auto direction = [](int k) { return directions[k]; };
  const double t_in = std::max(r0 - kInside, 0.0);
  std::array<RayProfile<C>, kRimRays> rays;
  for (int k = 0; k < kRimRays; ++k) rays[k] = readRay<C>(image, c0, t_in, direction(k), level);
  // The rim along each usable ray whose neighbours see the same background: no boundary between
  // two backgrounds (where the finger meets the table) lies at the rim.
  std::array<double, kRimRays> rim_px;  // along each ray from the guess; −1: not found
  rim_px.fill(-1);
  for (int k = 0; k < kRimRays; ++k) {
    const RayProfile<C>& ray = rays[k];
    const double tolerance = flatTolerance((level - ray.background).norm());
    bool same_background = ray.usable;
    for (int n : {-1, 1}) {
      const RayProfile<C>& other = rays[(k + n + kRimRays) % kRimRays];
      same_background = same_background && other.usable && (other.background - ray.background).norm() <= tolerance;
    }
    if (!same_background) continue;
    if (const auto t = rimAlong<C>(ray, level)) rim_px[k] = t_in + *t;
  }
  // A ray next to one that failed is not trusted either: whatever spoilt that one (the finger's
  // edge, a third surface) may reach into the pixels this one crosses.
  std::vector<Eigen::Vector2d> points, kept;
  std::vector<double> angles;
  for (int k = 0; k < kRimRays; ++k) {
    if (rim_px[k] < 0 || rim_px[(k + 1) % kRimRays] < 0 || rim_px[(k + kRimRays - 1) % kRimRays] < 0) continue;
    points.push_back(rim_px[k] * direction(k));  // relative to the guess: the conic is better conditioned
    angles.push_back(2 * std::numbers::pi * (k + 0.5) / kRimRays);
  }
  const std::optional<Conic> conic = fitRobust(points, angles, kept);
  if (!conic) return std::nullopt;
  double ss = 0;
  for (const auto& p : kept) ss += conic->distance(p) * conic->distance(p);
  RimFit r;
  r.centre_px = c0 + conic->centre();
  r.semi_axes_px = conic->semiAxes();
  r.rays_used = static_cast<int>(kept.size());
  r.rms_residual_px = std::sqrt(ss / kept.size());
  if (!r.centre_px.allFinite() || (r.centre_px - c0).norm() > 0.5 * r0 + 1) return std::nullopt;
  return r;
}

}  // namespace

std::optional<RimFit> fitRim(const cv::Mat& image, const Eigen::Vector2d& centre_guess_px, double radius_guess_px,
                             const Eigen::Vector3d& level) {
  if (image.depth() != CV_8U || radius_guess_px <= 0) return std::nullopt;
  if (image.channels() == 1) return fit<1>(image, centre_guess_px, radius_guess_px, level.head<1>());
  if (image.channels() == 3) return fit<3>(image, centre_guess_px, radius_guess_px, level);
  return std::nullopt;
}

}  // namespace rhecs::vision
