#include "edge_tracker.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace rhecs::vision {

namespace {

constexpr int kMaxHalf = 64;  // the profile buffers' half size; EdgeSearch::half_width_px is clamped to it

/// A tracked edge's step, in units of its learned levels (0 → 1), must rise by at least this much
/// over the window: a prediction a few pixels off may put part of the window past the vertex, so
/// less than the whole step is seen on the first pass; a step of other levels shows clipped.
constexpr double kMinLevelFraction = 0.5;

/// The orientations are low-passed over frames with this gain (see trackCorner).
constexpr double kOrientationGain = 0.3;

Eigen::Vector2d rotate(const Eigen::Vector2d& v, double a) {
  return {std::cos(a) * v.x() - std::sin(a) * v.y(), std::sin(a) * v.x() + std::cos(a) * v.y()};
}

/// The pixels across an edge are scanned along image rows (an edge nearer vertical) or columns
/// (nearer horizontal) — raw pixels, not interpolated. An anti-aliased step then spans only the
/// pixels the line passes through (two, for a near-axis edge), so a neighbouring step 2–3 px away
/// stays separate; bilinear sampling across the line would blur each over three pixels and merge
/// the box's weak front/side edge into the side face's silhouette next to it. `major` is the
/// coordinate stepped along the edge, `minor` the one scanned.
struct Scan {
  bool rows;               // true: one scan per image row (major = y, minor = x)
  double sigma;            // ±1: the normal's sign along +minor
  double major_per_px;     // |d major / d s| (≥ 1/√2)
  double minor_per_major;  // the predicted line's slope
};

Scan scanFor(const Eigen::Vector2d& dir) {
  Scan sc;
  sc.rows = std::abs(dir.y()) >= std::abs(dir.x());
  const double dmaj = sc.rows ? dir.y() : dir.x(), dmin = sc.rows ? dir.x() : dir.y();
  sc.sigma = sc.rows ? (dir.y() > 0 ? -1 : 1) : (dir.x() > 0 ? 1 : -1);  // the normal (−dir.y, dir.x) along +minor
  sc.major_per_px = std::abs(dmaj);
  sc.minor_per_major = dmin / dmaj;
  return sc;
}

/// How pixels enter a profile: as they are, or, once an edge's levels are learned, mapped to
/// (grey − levels[0]) / (levels[1] − levels[0]) clipped to [0, 1]. A table: cheaper than a
/// division and two compares per pixel, built once per edge search.
struct LevelMap {
  float value[256];
  explicit LevelMap(const double* levels) {
    if (!levels) {
      for (int v = 0; v < 256; ++v) value[v] = static_cast<float>(v);
      return;
    }
    const double inv = 1.0 / (levels[1] - levels[0]);
    for (int v = 0; v < 256; ++v) value[v] = static_cast<float>(std::clamp((v - levels[0]) * inv, 0.0, 1.0));
  }
};

/// One half window's profile: for every scan line whose crossing with the predicted line is
/// s_from..s_to from the corner along it, the pixels minor = round(crossing) + k − half, through
/// `map`, averaged over the lines (the crossing's integer part aligned, so a straight edge stays a
/// step). Also the mean crossing (major, minor) and the mean of crossing − round(crossing).
struct HalfProfile {
  double p[2 * kMaxHalf + 1];
  int lines = 0;
  double mean_major = 0, mean_minor = 0, mean_frac = 0;
};

/// False when the window leaves the image or holds no scan line.
bool scanHalf(const cv::Mat& g, const Scan& sc, const Eigen::Vector2d& at, const Eigen::Vector2d& dir, double s_from,
              double s_to, int half, const LevelMap& level_map, HalfProfile& out) {
  const double c_major = sc.rows ? at.y() : at.x(), c_minor = sc.rows ? at.x() : at.y();
  const double dmaj = sc.rows ? dir.y() : dir.x();
  const int n = 2 * half + 1;
  std::fill(out.p, out.p + n, 0.0);
  double m_lo = c_major + dmaj * s_from, m_hi = c_major + dmaj * s_to;
  if (m_lo > m_hi) std::swap(m_lo, m_hi);
  const int first = static_cast<int>(std::ceil(m_lo)), last = static_cast<int>(std::ceil(m_hi)) - 1;
  const int major_size = sc.rows ? g.rows : g.cols, minor_size = sc.rows ? g.cols : g.rows;
  if (first < 0 || last >= major_size || last < first) return false;
  const float* map = level_map.value;
  const std::size_t step = g.step1();
  const std::uint8_t* base = g.ptr<std::uint8_t>(0);
  for (int m = first; m <= last; ++m) {
    const double crossing = c_minor + (m - c_major) * sc.minor_per_major;
    const int centre = static_cast<int>(std::lround(crossing));
    if (centre - half < 0 || centre + half >= minor_size) return false;
    if (sc.rows) {
      const std::uint8_t* row = base + m * step + (centre - half);
      for (int k = 0; k < n; ++k) out.p[k] += map[row[k]];
    } else {
      const std::uint8_t* col = base + (centre - half) * step + m;
      for (int k = 0; k < n; ++k) out.p[k] += map[col[k * step]];
    }
    out.mean_major += m, out.mean_minor += crossing, out.mean_frac += crossing - centre;
    ++out.lines;
  }
  const double inv = 1.0 / out.lines;
  for (int k = 0; k < n; ++k) out.p[k] *= inv;
  out.mean_major *= inv, out.mean_minor *= inv, out.mean_frac *= inv;
  return true;
}

/// A step in a profile: the forward differences j0..j1 (between samples j and j + 1) of one sign.
struct Step {
  int j0 = 0, j1 = 0, sign = 0;
  double height = 0;  // |profile[j1 + 1] − profile[j0]|
  double peak = 0;    // the largest difference
  double centre = 0;  // profile index of the step (sub-pixel)
};

/// The first moment of the differences j0..j1: the step's position. It preserves the profile's
/// area, so it is exact for an anti-aliased (box-filtered) edge of any slope as long as the run
/// holds every pixel the line passes through: on each scan line, the area on one side of the line
/// within the pixel row is the line's position at the row's centre.
double moment(const double* p, int j0, int j1) {
  double m0 = 0, m1 = 0;
  for (int j = j0; j <= j1; ++j) {
    const double d = p[j + 1] - p[j];
    m0 += d, m1 += d * (j + 0.5);
  }
  return std::abs(m0) > 1e-12 ? m1 / m0 : 0.5 * (j0 + j1 + 1);
}

/// The steps of a profile: runs of differences of one sign, split where a run dips to under a third
/// of its peaks on both sides (two steps whose pixels touch), with a peak of at least `min_peak`.
int findSteps(const double* p, int n, double min_peak, Step* steps, int max_steps) {
  auto fd = [p](int j, int sign) { return sign * (p[j + 1] - p[j]); };
  int count = 0;
  for (int j = 0; j < n - 1 && count < max_steps;) {
    const double d = p[j + 1] - p[j];
    if (d == 0) {
      ++j;
      continue;
    }
    const int sign = d > 0 ? 1 : -1;
    int end = j;
    while (end + 1 < n - 1 && fd(end + 1, sign) > 0) ++end;
    int from = j;
    double left = fd(j, sign);  // the peak since `from`
    for (int v = j + 1; v < end && count < max_steps; ++v) {
      const double dv = fd(v, sign);
      left = std::max(left, fd(v - 1, sign));
      if (dv > fd(v - 1, sign) || dv > fd(v + 1, sign)) continue;  // not a valley
      double right = 0;
      for (int a = v + 1; a <= end; ++a) right = std::max(right, fd(a, sign));
      if (dv < std::min(left, right) / 3) {
        steps[count++] = Step{from, v - 1, sign, 0, left, 0};
        from = v + 1, left = 0;
      }
    }
    if (count < max_steps) {
      double peak = 0;
      for (int a = from; a <= end; ++a) peak = std::max(peak, fd(a, sign));
      steps[count++] = Step{from, end, sign, 0, peak, 0};
    }
    j = end + 1;
  }
  int kept = 0;
  for (int i = 0; i < count; ++i) {
    Step st = steps[i];
    if (st.peak < min_peak) continue;
    st.height = std::abs(p[st.j1 + 1] - p[st.j0]);
    st.centre = moment(p, st.j0, st.j1);
    steps[kept++] = st;
  }
  return kept;
}

struct EdgeLine {
  Eigen::Vector2d point, direction;
  int polarity = 0;
  double level_grey[2] = {0, 0};  // either side (behind, ahead of the normal)
  double strength = 0;            // grey levels per pixel across the step
  bool measured_direction = false;
};

/// One edge, searched in its window (s = start..start + length from the corner `at`): the step is
/// chosen on the whole window's profile, then located in its near and far halves, and the line is
/// the one through the two half-window points. That measures the edge's orientation directly,
/// where XVision's strength-versus-orientation parabola over θ − δ, θ, θ + δ is good to a few mrad,
/// which the ~9-px lever to the vertex turns into tenths of a pixel.
std::optional<EdgeLine> findEdge(const cv::Mat& g, const Eigen::Vector2d& at, const Edge& edge, const EdgeSearch& s,
                                 bool update_direction) {
  const Eigen::Vector2d& dir = edge.direction;
  const Scan sc = scanFor(dir);
  // half_width_px is across the line; along a scan line that is 1/|d major/d s| longer.
  const int half = std::clamp(static_cast<int>(std::ceil(s.half_width_px / sc.major_per_px)) + 2, 3, kMaxHalf);
  const int n = 2 * half + 1;
  const bool learned = edge.polarity != 0;
  const LevelMap level_map(learned ? edge.level_grey : nullptr);
  HalfProfile near, far;
  const double s_mid = s.start_px + s.length_px / 2;
  if (!scanHalf(g, sc, at, dir, s.start_px, s_mid, half, level_map, near) ||
      !scanHalf(g, sc, at, dir, s_mid, s.start_px + s.length_px, half, level_map, far))
    return std::nullopt;  // the window leaves the image
  double whole[2 * kMaxHalf + 1];
  const double wn = static_cast<double>(near.lines) / (near.lines + far.lines);
  for (int k = 0; k < n; ++k) whole[k] = wn * near.p[k] + (1 - wn) * far.p[k];
  const double whole_frac = wn * near.mean_frac + (1 - wn) * far.mean_frac;
  const double contrast_grey = learned ? std::abs(edge.level_grey[1] - edge.level_grey[0]) : 1.0;
  const double min_peak = s.min_contrast / 2 / contrast_grey;
  // Offset across the predicted line (px, along the normal) of a profile position.
  auto across = [&](double centre, double frac) { return sc.sigma * sc.major_per_px * (centre - half - frac); };
  constexpr int kMaxSteps = 16;
  Step steps[kMaxSteps];
  auto choose = [&](const double* p, double frac) -> std::optional<Step> {
    const int found = findSteps(p, n, min_peak, steps, kMaxSteps);
    const Step* best = nullptr;
    double best_t = 0;
    for (int i = 0; i < found; ++i) {
      const Step& st = steps[i];
      const int polarity = st.sign * static_cast<int>(sc.sigma);
      // Tracking: the mapped step rises (0 → 1) along the normal, by most of the learned levels.
      if (learned && (polarity != 1 || st.height < kMinLevelFraction)) continue;
      if (st.j0 < 1 || st.j1 > n - 3) continue;  // at the profile's rim: not measured whole
      const double t = across(st.centre, frac);
      if (std::abs(t) > s.half_width_px) continue;
      // Nearest the prediction wins; on the first detection a stronger step within 1 px of the
      // nearest is preferred (a weak wiggle next to a strong edge is not an edge).
      const bool wins = !best || std::abs(t) < std::abs(best_t) - (learned ? 0.0 : 1.0) ||
                        (!learned && std::abs(t) < std::abs(best_t) + 1.0 && st.height > best->height);
      if (wins) best = &st, best_t = t;
    }
    return best ? std::optional<Step>(*best) : std::nullopt;
  };
  // The step is chosen on the whole window; failing that (a prediction a few pixels off puts part
  // of the window past the vertex, or past the face's far end), on the near half, then the far one.
  int chosen_on = 0;  // 0: whole, 1: near half, 2: far half
  std::optional<Step> best = choose(whole, whole_frac);
  if (!best) best = choose(near.p, near.mean_frac), chosen_on = 1;
  if (!best) best = choose(far.p, far.mean_frac), chosen_on = 2;
  if (!best) return std::nullopt;

  EdgeLine line;
  const double* p = chosen_on == 0 ? whole : chosen_on == 1 ? near.p : far.p;
  if (learned) {
    line.polarity = edge.polarity;
    line.level_grey[0] = edge.level_grey[0], line.level_grey[1] = edge.level_grey[1];
  } else {
    // Learned here: the levels at the step's two ends, ordered along the normal.
    const double a = p[best->j0], b = p[best->j1 + 1];
    line.level_grey[0] = sc.sigma > 0 ? a : b, line.level_grey[1] = sc.sigma > 0 ? b : a;
    line.polarity = line.level_grey[1] > line.level_grey[0] ? 1 : -1;
  }
  line.strength = best->peak * contrast_grey;
  // The step in each half, over the same pixels: at the mean crossing of the half's scan lines.
  auto pointOf = [&](const HalfProfile& h) {
    const double minor = h.mean_minor + (moment(h.p, best->j0, best->j1) - half - h.mean_frac);
    return sc.rows ? Eigen::Vector2d(minor, h.mean_major) : Eigen::Vector2d(h.mean_major, minor);
  };
  const Eigen::Vector2d point[2] = {pointOf(near), pointOf(far)};
  line.direction = dir;
  if (chosen_on != 0) {
    // Seen in one half only: its point, the orientation kept; the next pass, from the corrected
    // corner, sees the whole window.
    line.point = point[chosen_on - 1];
    return line;
  }
  line.point = wn * point[0] + (1 - wn) * point[1];
  Eigen::Vector2d measured = point[1] - point[0];
  if (update_direction && measured.dot(dir) > 0 && measured.norm() >= 1) {
    measured.normalize();
    // The turn limited to δ per pass: a window that saw something else must not swing the edge round.
    const double turn = std::atan2(dir.x() * measured.y() - dir.y() * measured.x(), dir.dot(measured));
    line.direction = rotate(dir, std::clamp(turn, -s.angle_step_rad, s.angle_step_rad));
    line.measured_direction = true;
  }
  return line;
}

std::optional<Eigen::Vector2d> intersect(const Eigen::Vector2d& p0, const Eigen::Vector2d& d0, const Eigen::Vector2d& p1,
                                         const Eigen::Vector2d& d1) {
  Eigen::Matrix2d A;
  A << d0, -d1;
  if (std::abs(A.determinant()) < 0.2) return std::nullopt;  // the edges are (nearly) parallel: no corner
  const Eigen::Vector2d uv = A.inverse() * (p1 - p0);
  return p0 + uv[0] * d0;
}

}  // namespace

std::optional<Corner> trackCorner(const cv::Mat& grey, const Corner& predicted, const EdgeSearch& s, double* contrast) {
  if (grey.empty() || grey.type() != CV_8UC1) return std::nullopt;
  Corner c = predicted;
  double weakest = 0;
  EdgeLine line[2];
  bool measured[2] = {false, false};
  // Each pass searches the edges from the last corner estimate, then moves the corner to their
  // intersection. The first pass may see the vertex or the neighbouring faces in its windows (the
  // prediction is up to the motion per frame off), so it only moves the corner; later passes start
  // close to the truth, with the windows clear of the vertex, measure the orientations too, and
  // settle in two or three.
  constexpr int kMaxPasses = 5;
  for (int pass = 0; pass < kMaxPasses; ++pass) {
    weakest = 1e9;
    for (int e = 0; e < 2; ++e) {
      const auto l = findEdge(grey, c.position_px, c.edges[e], s, pass > 0);
      if (!l) return std::nullopt;
      line[e] = *l;
      measured[e] = measured[e] || l->measured_direction;
      weakest = std::min(weakest, l->strength);
    }
    const auto moved = intersect(line[0].point, line[0].direction, line[1].point, line[1].direction);
    if (!moved || (*moved - predicted.position_px).norm() > 2 * s.half_width_px) return std::nullopt;
    const double step_px = (*moved - c.position_px).norm();
    c.position_px = *moved;
    for (int e = 0; e < 2; ++e) {
      c.edges[e].direction = line[e].direction;
      c.edges[e].polarity = line[e].polarity;
      c.edges[e].level_grey[0] = line[e].level_grey[0], c.edges[e].level_grey[1] = line[e].level_grey[1];
    }
    if (pass > 0 && step_px < 0.005) break;  // settled: a further pass would move it by less
  }
  // The orientations, low-passed over frames. One frame's is good to the position error of each
  // half window over its 6-px spacing — noise, and on the simulator the 1/6-px steps of 6×6-ray
  // coverage along a near-axis edge — and the ~9-px lever to the vertex multiplies it. An edge's
  // orientation changes slowly (the box does not spin in the image), so averaging over a few frames
  // costs a lag of a few frames' turn and no position lag: the lines still pass through this
  // frame's edge points. On the first detection the given orientation is only a guess: not blended.
  bool blended = false;
  for (int e = 0; e < 2; ++e) {
    if (predicted.edges[e].polarity == 0 || !measured[e]) continue;
    c.edges[e].direction =
        ((1 - kOrientationGain) * predicted.edges[e].direction + kOrientationGain * c.edges[e].direction).normalized();
    blended = true;
  }
  if (blended) {
    const auto at = intersect(line[0].point, c.edges[0].direction, line[1].point, c.edges[1].direction);
    if (!at) return std::nullopt;
    c.position_px = *at;
  }
  if (contrast) *contrast = weakest;
  return c;
}

}  // namespace rhecs::vision
