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
using Colour = Eigen::Matrix<float, C, 1>;

struct Conic {
  // a x² + b xy + c y² + d x + e y + f = 0, in coordinates relative to the guess.
  double a = 1, b = 0, c = 1, d = 0, e = 0, f = -1;
  Eigen::Vector2d centre() const {
    const double det = 4 * a * c - b * b;
    return {(b * e - 2 * c * d) / det, (b * d - 2 * a * e) / det};
  }
  bool isEllipse() const { return 4 * a * c - b * b > 1e-9 * (a * a + c * c); }
  /// Distance of p from the curve, to first order: F(p) / |∇F(p)|.
  double distance(const Eigen::Vector2d& p) const {
    const double x = p.x(), y = p.y();
    const double F = a * x * x + b * x * y + c * y * y + d * x + e * y + f;
    const double gx = 2 * a * x + b * y + d, gy = b * x + 2 * c * y + e;
    return F / std::max(std::sqrt(gx * gx + gy * gy), 1e-12);
  }
  Eigen::Vector2d semiAxes() const {
    const Eigen::Vector2d o = centre();
    const double k = -(a * o.x() * o.x() + b * o.x() * o.y() + c * o.y() * o.y() + d * o.x() + e * o.y() + f);
    // The eigenvalues of [[a, b/2], [b/2, c]], the larger first.
    const double mean = (a + c) / 2, half = std::sqrt((a - c) * (a - c) / 4 + b * b / 4);
    return {std::sqrt(std::max(k / (mean - half), 0.0)), std::sqrt(std::max(k / (mean + half), 0.0))};
  }
};

/// Least-squares conic through the points: an ellipse normalised by a + c = 1 (which does not
/// depend on the rotation of the axes), or a circle (a = c = 1, b = 0). Solved by the normal
/// equations of fixed size, on coordinates divided by `scale` (about the points' distance from
/// the origin) so that x², x and 1 are of one order: `p` holds the points so divided (once per
/// marker: this runs up to three times per marker per frame).
std::optional<Conic> fitConic(const std::vector<Eigen::Vector2d>& p, bool ellipse, double scale) {
  Conic k;
  if (ellipse) {
    Eigen::Matrix<double, 5, 5> AtA = Eigen::Matrix<double, 5, 5>::Zero();
    Eigen::Matrix<double, 5, 1> Atb = Eigen::Matrix<double, 5, 1>::Zero();
    for (const auto& q : p) {
      const double x = q.x(), y = q.y();
      const Eigen::Matrix<double, 5, 1> row(x * x - y * y, x * y, x, y, 1);
      AtA.noalias() += row * row.transpose();
      Atb.noalias() += row * (-y * y);
    }
    const Eigen::Matrix<double, 5, 1> s = AtA.ldlt().solve(Atb);
    // Back to pixels: x = scale · x' multiplies the linear terms by scale, the constant by scale².
    k = Conic{s[0], s[1], 1 - s[0], s[2] * scale, s[3] * scale, s[4] * scale * scale};
    if (!k.isEllipse()) return std::nullopt;
  } else {
    // Kåsa's circle: x² + y² + d x + e y + f = 0 by linear least squares, its 3×3 normal
    // equations summed by hand.
    double sxx = 0, sxy = 0, syy = 0, sx = 0, sy = 0, sxz = 0, syz = 0, sz = 0;
    for (const auto& q : p) {
      const double x = q.x(), y = q.y(), z = x * x + y * y;
      sxx += x * x, sxy += x * y, syy += y * y, sx += x, sy += y, sxz += x * z, syz += y * z, sz += z;
    }
    Eigen::Matrix3d AtA;
    AtA << sxx, sxy, sx, sxy, syy, sy, sx, sy, static_cast<double>(p.size());
    const Eigen::Vector3d s = AtA.ldlt().solve(Eigen::Vector3d(-sxz, -syz, -sz));
    k = Conic{1, 0, 1, s[0] * scale, s[1] * scale, s[2] * scale * scale};
  }
  if (!k.centre().allFinite()) return std::nullopt;
  return k;
}

/// The largest angular gap between the points used, rad; `angles` ascending.
double largestGap(const std::vector<double>& angles) {
  double gap = 2 * std::numbers::pi - (angles.back() - angles.front());
  for (std::size_t i = 1; i < angles.size(); ++i) gap = std::max(gap, angles[i] - angles[i - 1]);
  return gap;
}

/// The distance between two colours (grey: the difference's magnitude, without a square root).
template <int C>
float distance(const Colour<C>& a, const Colour<C>& b) {
  if constexpr (C == 1) return std::abs(a[0] - b[0]);
  else return (a - b).norm();
}

/// atan2 to within 1e-5 rad (Abramowitz & Stegun 4.4.49 on the octant), rad in (−π, π]: the rim points'
/// angles only judge how much of the rim the fit saw.
double roughAngle(double y, double x) {
  const double ax = std::abs(x), ay = std::abs(y), lo = std::min(ax, ay), hi = std::max(ax, ay);
  if (hi == 0) return 0;
  const double t = lo / hi, t2 = t * t;
  double a = t * (0.99997726 + t2 * (-0.33262347 + t2 * (0.19354346 + t2 * (-0.11643287 + t2 * (0.05265332 - 0.01172120 * t2)))));
  if (ay > ax) a = std::numbers::pi / 2 - a;
  if (x < 0) a = std::numbers::pi - a;
  return y < 0 ? -a : a;
}

/// The nearest integer (halves up), without a call into libm.
int nearestInt(double v) {
  const int i = static_cast<int>(v + 0.5);
  return i - (static_cast<double>(i) > v + 0.5);
}

/// How far from its mean a flat background may stray (noise, shading), grey levels.
float flatTolerance(float contrast) { return std::max(8.0f, 0.12f * contrast); }

// A run is 9 pixels from 3 inside the guessed rim to 5 outside (the guess is good to ±1 px).
// A straight edge at up to 45° to the run covers at most two of its pixels partly: the two pixels
// after those are the run's background, the surface just outside the rim. Whatever lies beyond
// them (the finger, 2 px past the top of the fingertip ball) does not matter.
constexpr int kRunPixels = 9, kRunInside = 3, kBackgroundPixels = 2;

template <int C>
struct Run {
  int x = 0, y = 0;          ///< the first pixel, inside the marker
  int step_x = 0, step_y = 0;  ///< one pixel outwards: (±1, 0) along a row, (0, ±1) along a column
  std::array<Colour<C>, kRunPixels> colour;
  int length = 0;       ///< the pixels up to the end of the background
  Colour<C> background = Colour<C>::Zero();  // read (for its tolerance) even where the run is unusable
  bool usable = false;  ///< inside the image, with a flat background of enough contrast
  float contrast = 0;   ///< between the marker's colour and the background; set where usable
  double rim = -1;      ///< the rim's distance from the first pixel's centre; < 0: not found
};

/// The image as the runs read it: its geometry looked up once per fit, not once per run.
struct Pixels {
  const std::uint8_t* data;
  std::ptrdiff_t row_step;  ///< bytes
  int cols, rows;
};

template <int C>
void readRun(const Pixels& image, const Colour<C>& level, Run<C>& run) {
  const int last_x = run.x + (kRunPixels - 1) * run.step_x, last_y = run.y + (kRunPixels - 1) * run.step_y;
  if (std::min(run.x, last_x) < 0 || std::min(run.y, last_y) < 0 || std::max(run.x, last_x) >= image.cols ||
      std::max(run.y, last_y) >= image.rows)
    return;
  const std::ptrdiff_t stride = run.step_y * image.row_step + C * run.step_x;
  const std::uint8_t* p = image.data + run.y * image.row_step + C * run.x;
  for (int j = 0; j < kRunPixels; ++j, p += stride)
    for (int c = 0; c < C; ++c) run.colour[j][c] = p[c];
  // The ramp begins at the first pixel that is not the marker's colour (within the tolerance for
  // the largest contrast the run shows); the background is the two pixels after the ramp.
  const float marker_tolerance = flatTolerance(distance<C>(level, run.colour[kRunPixels - 1]));
  int ramp = 1;
  while (ramp < kRunPixels && distance<C>(run.colour[ramp], level) <= marker_tolerance) ++ramp;
  const int first_background = ramp + 2;
  if (first_background + kBackgroundPixels > kRunPixels) return;
  run.length = first_background + kBackgroundPixels;
  run.background = Colour<C>::Zero();
  for (int j = first_background; j < run.length; ++j) run.background += run.colour[j];
  run.background /= static_cast<float>(kBackgroundPixels);
  const float contrast = run.contrast = distance<C>(level, run.background);
  run.usable = contrast >= 20;
  for (int j = first_background; j < run.length && run.usable; ++j)
    run.usable = distance<C>(run.colour[j], run.background) <= flatTolerance(contrast);
}

/// The rim's distance from the run's first pixel, or nothing when the run does not cross one
/// clean edge from the marker to its background.
template <int C>
std::optional<double> rimAlong(const Run<C>& run, const Colour<C>& level) {
  const Colour<C> span = level - run.background;
  const float contrast = run.contrast, tolerance = flatTolerance(contrast) / contrast;
  const float per_contrast2 = 1 / (contrast * contrast);
  std::array<float, kRunPixels> coverage;  // the pixel as a mix of marker (1) and background (0)
  const int n = run.length;
  for (int j = 0; j < n; ++j) {
    const Colour<C> p = run.colour[j] - run.background;
    coverage[j] = p.dot(span) * per_contrast2;
    // In colour a pixel may project onto the marker–background line without being a mix of the
    // two (the table seen between a red ball and a dark finger looks 80 % red in that projection):
    // every pixel must lie on the line.
    if constexpr (C > 1)
      if ((p - coverage[j] * span).norm() > flatTolerance(contrast)) return std::nullopt;
  }
  // The last crossing of coverage ½ before the background: where the rim is, roughly.
  float t_half = -1;
  for (int j = n - kBackgroundPixels - 1; j > 0 && t_half < 0; --j)
    if (coverage[j - 1] >= 0.5f && coverage[j] < 0.5f)
      t_half = static_cast<float>(j - 1) + (coverage[j - 1] - 0.5f) / (coverage[j - 1] - coverage[j]);
  if (t_half < 0) return std::nullopt;
  // A clean rim: marker inside and the run's background outside, right up to the ramp (a straight
  // edge at ≤ 45° leaves every pixel 1 px inside its ½ point whole, and every one 1 px outside
  // empty; 1.25 px allows for the rim's curvature). A third surface touching the rim (a far edge,
  // the finger) shows as a dip or a bump there; a strip of table between the ball and the finger,
  // lighter than the finger, moves the ½ point out to the finger and shows as coverage short of 1
  // within a pixel inside it. Pixels judged whole or empty count as exactly that: their noise
  // does not move the rim.
  // (Without branches: which case a pixel falls in depends on the noise, and mispredicted
  // branches were most of this function's cost.)
  float sum = 0;
  int partial = 0;
  bool clean = true;
  for (int j = 0; j < n; ++j) {
    const float d = static_cast<float>(j) - t_half, c = coverage[j];
    const bool whole = d <= -1.0f, empty = d >= 1.25f, ramp = !whole && !empty;
    clean &= !whole || c >= 1 - tolerance;
    clean &= !empty || std::abs(c) <= tolerance;
    clean &= !ramp || (c >= -tolerance && c <= 1 + tolerance);
    sum += whole ? 1.0f : ramp ? c : 0.0f;
    partial += ramp && c > 0.2f && c < 0.8f;
  }
  if (!clean) return std::nullopt;
  // ... and one ramp, not two: a straight edge leaves at most one pixel of a row between 0.2 and
  // 0.8 covered; a strip of a third surface between marker and background (the table's edge seen
  // just past the rim, the table between the ball and the finger) leaves two or more.
  if (partial > 1) return std::nullopt;
  // The rim: pixels 0 … k−1 whole and the rest empty put it at k − ½, the coverage summed less ½.
  return sum - 0.5;
}

/// A conic through the rim points, robustly: two rounds judge outliers against a circle (stiff:
/// a few bad points cannot bend it their way) and drop those over 2.5 robust σ; the final fit is
/// an ellipse when enough points spread round the rim allow its five parameters (off the optical
/// axis a ball's image is elongated radially by 1/cos of the angle off the axis).
struct RobustFit {
  static constexpr int kCircleRounds = 2;
  std::vector<Eigen::Vector2d> scaled, kept;  // the points divided by the radius (fitConic)
  std::vector<double> kept_angles, residual, sorted;

  /// `points` relative to a guess of the centre, about `radius` from it.
  std::optional<Conic> operator()(const std::vector<Eigen::Vector2d>& points, const std::vector<double>& angles,
                                  double radius) {
    scaled.resize(points.size());
    for (std::size_t i = 0; i < points.size(); ++i) scaled[i] = {points[i].x() / radius, points[i].y() / radius};
    kept = scaled, kept_angles = angles;
    residual.resize(points.size());
    for (int round = 0; round <= kCircleRounds; ++round) {
      const double gap = kept.size() < 8 ? 2 * std::numbers::pi : largestGap(kept_angles);
      if (gap > std::numbers::pi) return std::nullopt;
      const bool last = round == kCircleRounds;
      const bool ellipse = last && kept.size() >= 20 && gap < 0.85 * std::numbers::pi;
      std::optional<Conic> conic = fitConic(kept, ellipse, radius);
      if (!conic && ellipse) conic = fitConic(kept, false, radius);
      if (!conic || last) return conic;
      for (std::size_t i = 0; i < points.size(); ++i) residual[i] = std::abs(conic->distance(points[i]));
      sorted = residual;
      std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
      const double limit = std::max(0.045, 2.5 * 1.4826 * sorted[sorted.size() / 2]);
      const std::size_t before = kept.size();
      kept.clear(), kept_angles.clear();
      for (std::size_t i = 0; i < points.size(); ++i)
        if (residual[i] <= limit) kept.push_back(scaled[i]), kept_angles.push_back(angles[i]);
      // The same points again would give the same circle: straight to the last fit.
      if (kept.size() == before && round < kCircleRounds - 1) round = kCircleRounds - 1;
    }
    return std::nullopt;
  }
};

/// The runs across the guessed rim, in order round it (angles ascending from −45°, image y down):
/// rows on the right, columns along the bottom, rows on the left, columns along the top.
template <int C>
void placeRuns(const Eigen::Vector2d& c0, double r0, std::vector<Run<C>>& runs) {
  runs.clear();
  const double h = r0 * std::numbers::sqrt2 / 2;  // where the rim turns through 45°
  auto add = [&](int x, int y, int step_x, int step_y) {
    Run<C>& r = runs.emplace_back();
    r.x = x, r.y = y, r.step_x = step_x, r.step_y = step_y;
  };
  auto across = [&](double offset) { return std::sqrt(std::max(r0 * r0 - offset * offset, 0.0)); };
  const int y0 = static_cast<int>(std::ceil(c0.y() - h)), y1 = static_cast<int>(std::floor(c0.y() + h));
  // Columns strictly inside ±h, so that a pixel at exactly 45° is crossed once.
  const int x0 = static_cast<int>(std::floor(c0.x() - h)) + 1, x1 = static_cast<int>(std::ceil(c0.x() + h)) - 1;
  for (int y = y0; y <= y1; ++y) add(nearestInt(c0.x() + across(y - c0.y())) - kRunInside, y, 1, 0);
  for (int x = x1; x >= x0; --x) add(x, nearestInt(c0.y() + across(x - c0.x())) - kRunInside, 0, 1);
  for (int y = y1; y >= y0; --y) add(nearestInt(c0.x() - across(y - c0.y())) + kRunInside, y, -1, 0);
  for (int x = x0; x <= x1; ++x) add(x, nearestInt(c0.y() - across(x - c0.x())) + kRunInside, 0, -1);
}

template <int C>
struct Workspace {
  std::vector<Run<C>> runs;
  std::vector<Eigen::Vector2d> points;
  std::vector<double> angles;
  std::vector<float> channel;  // the runs' backgrounds, one channel at a time
  RobustFit robust;
};

template <int C>
std::optional<RimFit> fit(const cv::Mat& image, const Eigen::Vector2d& c0, double r0, const Colour<C>& level) {
  thread_local Workspace<C> w;
  std::vector<Run<C>>& runs = w.runs;
  placeRuns<C>(c0, r0, runs);
  const int n = static_cast<int>(runs.size());
  if (n < 8) return std::nullopt;
  const Pixels pixels{image.data, static_cast<std::ptrdiff_t>(image.step[0]), image.cols, image.rows};
  for (Run<C>& run : runs) readRun<C>(pixels, level, run);
  // The marker's background: the one most of its rim is seen against (the median of the runs'
  // backgrounds, channel by channel). Where another one shows (the finger, attached by its stalk
  // at the top of the fingertip ball), something touches the marker: the pixels at the rim there
  // may hold a third surface (the stalk, a strip of table) that no two-colour mix explains.
  Colour<C> background;
  {
    std::vector<float>& channel = w.channel;
    for (int c = 0; c < C; ++c) {
      channel.clear();
      for (const Run<C>& run : runs)
        if (run.usable) channel.push_back(run.background[c]);
      if (channel.empty()) return std::nullopt;
      std::nth_element(channel.begin(), channel.begin() + static_cast<long>(channel.size() / 2), channel.end());
      background[c] = channel[channel.size() / 2];
    }
  }
  // The rim along each usable run that sees the marker's background, as its neighbours do: no
  // boundary between two backgrounds lies at the rim. Where that leaves too little rim to fit,
  // the runs against the other backgrounds are taken too.
  std::optional<Conic> conic;
  for (const bool only_the_marker_background : {true, false}) {
    bool left_out = false;
    for (int k = 0; k < n; ++k) {
      Run<C>& run = runs[k];
      run.rim = -1;
      const float tolerance = flatTolerance(run.contrast);  // used only where the run is usable
      bool same_background = run.usable;
      if (only_the_marker_background && same_background && distance<C>(run.background, background) > tolerance)
        same_background = false, left_out = true;
      for (const int other_k : {k == 0 ? n - 1 : k - 1, k == n - 1 ? 0 : k + 1}) {
        const Run<C>& other = runs[other_k];
        same_background = same_background && other.usable && distance<C>(other.background, run.background) <= tolerance;
      }
      if (!same_background) continue;
      if (const auto t = rimAlong<C>(run, level)) run.rim = *t;
    }
    // A run next to one that failed is not trusted either: whatever spoilt that one (the finger's
    // edge, a third surface) may reach into the pixels this one crosses.
    w.points.clear(), w.angles.clear();
    for (int k = 0; k < n; ++k) {
      const Run<C>& run = runs[k];
      if (run.rim < 0 || runs[k == n - 1 ? 0 : k + 1].rim < 0 || runs[k == 0 ? n - 1 : k - 1].rim < 0) continue;
      // Relative to the guess: the conic is better conditioned.
      const Eigen::Vector2d p(run.x + run.step_x * run.rim - c0.x(), run.y + run.step_y * run.rim - c0.y());
      // Unwrapped: the runs go round the rim once, in order.
      double angle = roughAngle(p.y(), p.x());
      if (!w.angles.empty()) {
        const double turn = angle - w.angles.back();
        angle = w.angles.back() + (turn > std::numbers::pi ? turn - 2 * std::numbers::pi : turn < -std::numbers::pi ? turn + 2 * std::numbers::pi : turn);
      }
      w.points.push_back(p), w.angles.push_back(angle);
    }
    // Where the rim is far from the guess, two points either side of a change from rows to
    // columns may come out of order: put them back (insertion sort, the rest is in order
    // already). Points that went more than once round (a rim far from the guess) leave no gap:
    // the fit judges them.
    for (std::size_t i = 1; i < w.angles.size(); ++i)
      for (std::size_t j = i; j > 0 && w.angles[j - 1] > w.angles[j]; --j)
        std::swap(w.angles[j - 1], w.angles[j]), std::swap(w.points[j - 1], w.points[j]);
    conic = w.robust(w.points, w.angles, r0);
    if (conic || !left_out) break;
  }
  if (!conic) return std::nullopt;
  RimFit r;
  r.centre_px = c0 + conic->centre();
  r.semi_axes_px = conic->semiAxes();
  r.runs_read = n;
  r.runs_used = static_cast<int>(w.robust.kept.size());
  if (!r.centre_px.allFinite() || (r.centre_px - c0).norm() > 0.5 * r0 + 1) return std::nullopt;
  return r;
}

}  // namespace

std::optional<RimFit> fitRim(const cv::Mat& image, const Eigen::Vector2d& centre_guess_px, double radius_guess_px,
                             const Eigen::Vector3d& level) {
  // A guess far outside the image or absurdly large is no guess (and would overflow the runs' ints).
  if (image.depth() != CV_8U || !(radius_guess_px > 0) || radius_guess_px > 1000 || !centre_guess_px.allFinite() ||
      centre_guess_px.cwiseAbs().maxCoeff() > 1e6)
    return std::nullopt;
  if (image.channels() == 1) return fit<1>(image, centre_guess_px, radius_guess_px, level.head<1>().cast<float>());
  if (image.channels() == 3) return fit<3>(image, centre_guess_px, radius_guess_px, level.cast<float>());
  return std::nullopt;
}

}  // namespace rhecs::vision
