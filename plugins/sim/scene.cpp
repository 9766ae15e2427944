#include "scene.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <deque>
#include <future>
#include <mutex>
#include <random>
#include <string>

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif

namespace rhecs::sim {

FeaturePoints featurePoints(const FingerKinematics& finger, const SceneState& s) {
  const double h = s.object_size_m / 2;
  FeaturePoints f;
  f.fingertip = finger.forward(s.joints_rad);
  f.object_marker = s.object_centre_m + Eigen::Vector3d(h + s.marker_standoff_m, 0, 0);  // on (or in front of) the face towards the cameras
  f.object_corner = s.object_centre_m + Eigen::Vector3d(h, -h, h);     // top front corner, camera-1 side
  f.pad = s.pad_centre_m;
  return f;
}

namespace {

constexpr double kNoHit = std::numeric_limits<double>::infinity();

struct Hit {
  double t = kNoHit;
  int id = -1;  // -1: nothing (the background shows)
  const Shade* shade = nullptr;
};

/// The ray-primitive tests, split into what depends only on the ray's origin (the camera centre,
/// the same for every ray of a frame: computed once per frame) and what depends on its
/// direction. The arithmetic is the same, in the same order, as testing each ray from scratch,
/// so the images are bit-identical to that.

/// Cheap rejection: does the ray (d unit) pass within r of c, ahead of o?
struct NearSphere {
  Eigen::Vector3d oc;  // c - o
  double ocsq = 0, r = 0;
  NearSphere() = default;
  NearSphere(const Eigen::Vector3d& o, const Eigen::Vector3d& c, double radius) : oc(c - o), ocsq(oc.squaredNorm()), r(radius) {}
  bool operator()(const Eigen::Vector3d& d) const {
    const double along = oc.dot(d);
    return along > -r && ocsq - along * along <= r * r;
  }
};

struct SphereHit {
  Eigen::Vector3d oc;  // o - c
  double cc = 0;
  SphereHit() = default;
  SphereHit(const Eigen::Vector3d& o, const Eigen::Vector3d& c, double r) : oc(o - c), cc(oc.squaredNorm() - r * r) {}
  double operator()(const Eigen::Vector3d& d) const {
    const double b = oc.dot(d), h = b * b - cc;
    if (h < 0) return kNoHit;
    const double t = -b - std::sqrt(h);
    return t > 0 ? t : kNoHit;
  }
};

// Ray against a capsule (segment a–b, radius r); d is unit. After Inigo Quilez's formulation.
struct CapsuleHit {
  Eigen::Vector3d ba, oa, ob;  // b - a, o - a, o - b
  double baba = 0, baoa = 0, C = 0, cc_a = 0, cc_b = 0;
  CapsuleHit() = default;
  CapsuleHit(const Eigen::Vector3d& o, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r)
      : ba(b - a), oa(o - a), ob(o - b), baba(ba.dot(ba)), baoa(ba.dot(oa)) {
    C = baba * oa.dot(oa) - baoa * baoa - r * r * baba;
    cc_a = oa.dot(oa) - r * r, cc_b = ob.dot(ob) - r * r;
  }
  double operator()(const Eigen::Vector3d& d) const {
    const double bard = ba.dot(d), rdoa = d.dot(oa);
    const double A = baba - bard * bard, B = baba * rdoa - baoa * bard;
    double h = B * B - A * C;
    if (h < 0) return kNoHit;
    if (A > 1e-18) {
      const double t = (-B - std::sqrt(h)) / A, y = baoa + t * bard;
      if (y > 0 && y < baba) return t > 0 ? t : kNoHit;
    }
    const double y = baoa + ((A > 1e-18) ? (-B - std::sqrt(h)) / A : 0) * bard;
    const bool cap_a = y <= 0;
    const double bb = d.dot(cap_a ? oa : ob), cc = cap_a ? cc_a : cc_b;
    h = bb * bb - cc;
    if (h < 0) return kNoHit;
    const double t = -bb - std::sqrt(h);
    return t > 0 ? t : kNoHit;
  }
};

// Ray against an axis-aligned box; `face` gets 0..5 = −x, +x, −y, +y, −z, +z.
struct BoxHit {
  Eigen::Vector3d lo_o, hi_o;  // lo - o, hi - o
  std::array<bool, 3> outside{};  // o outside the slab of axis i (a ray parallel to it misses)
  BoxHit() = default;
  BoxHit(const Eigen::Vector3d& o, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) : lo_o(lo - o), hi_o(hi - o) {
    for (int i = 0; i < 3; ++i) outside[i] = o[i] < lo[i] || o[i] > hi[i];
  }
  double operator()(const Eigen::Vector3d& d, int& face) const {
    double tmin = -kNoHit, tmax = kNoHit;
    int enter = -1;
    for (int i = 0; i < 3; ++i) {
      if (std::abs(d[i]) < 1e-15) {
        if (outside[i]) return kNoHit;
        continue;
      }
      double t0 = lo_o[i] / d[i], t1 = hi_o[i] / d[i];
      int f = 2 * i;  // entering through the low face
      if (t0 > t1) std::swap(t0, t1), f = 2 * i + 1;
      if (t0 > tmin) tmin = t0, enter = f;
      tmax = std::min(tmax, t1);
      if (tmin > tmax) return kNoHit;
    }
    if (tmin <= 0) return kNoHit;
    face = enter;
    return tmin;
  }
};

using Rect = CameraRenderer::Rect;

/// Pixel rectangle covering the projection of an axis-aligned box (with a margin for distortion).
Rect screenBox(const CameraModel& cam, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  double u0 = kNoHit, v0 = kNoHit, u1 = -kNoHit, v1 = -kNoHit;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d p((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(), (i & 4) ? hi.z() : lo.z());
    auto px = cam.projectPoint(p);
    if (!px) return {0, 0, cam.intrinsics().width_px - 1, cam.intrinsics().height_px - 1};  // straddles the camera
    u0 = std::min(u0, px->x()), u1 = std::max(u1, px->x()), v0 = std::min(v0, px->y()), v1 = std::max(v1, px->y());
  }
  const int w = cam.intrinsics().width_px, h = cam.intrinsics().height_px;
  Rect r{static_cast<int>(std::floor(u0)) - 2, static_cast<int>(std::floor(v0)) - 2, static_cast<int>(std::ceil(u1)) + 2,
         static_cast<int>(std::ceil(v1)) + 2};
  r.x0 = std::max(r.x0, 0), r.y0 = std::max(r.y0, 0), r.x1 = std::min(r.x1, w - 1), r.y1 = std::min(r.y1, h - 1);
  return r;
}

}  // namespace

/// The dynamic objects of one frame.
struct CameraRenderer::Primitives {
  const SceneLayout& L;
  Eigen::Vector3d tip, joint2, elbow, link_end;
  Eigen::Vector3d box_lo, box_hi, marker_centre;
  Eigen::Vector3d link1_centre, link2_centre, box_centre;  // bounding spheres, for quick rejection
  double link1_reach, link2_reach, box_reach;
  double standoff = 0;  // of the marker disc from the box's face
  bool links;
  Rect rect[4];  // tip, link 1, link 2, box

  Primitives(const SceneLayout& layout, const FingerKinematics& finger, const SceneState& s, bool render_links)
      : L(layout), links(render_links) {
    const FingerGeometry& g = finger.geometry();
    const Eigen::Vector3d th = s.joints_rad + g.joint_offset_rad;
    // The base frame's axes in the world (domain/README.md §1.2): the identity's own columns
    // for an unrotated base, so that its figures are unchanged.
    const bool rotated = !g.base_rotation_rad.isZero(0.0);
    const Eigen::Matrix3d Rb = rotated ? g.baseRotation() : Eigen::Matrix3d::Identity();
    const Eigen::Vector3d radial = rotated ? Eigen::Vector3d(Rb * Eigen::Vector3d(std::cos(th[0]), std::sin(th[0]), 0))
                                           : Eigen::Vector3d(std::cos(th[0]), std::sin(th[0]), 0);
    const Eigen::Vector3d up = Rb.col(2);
    joint2 = g.base_m + g.l2_m * radial + g.l1_m * up;
    elbow = joint2 + g.l3_m * (std::cos(th[1]) * radial + std::sin(th[1]) * up);
    const Eigen::Vector3d distal = std::cos(th[2]) * radial + std::sin(th[2]) * up;
    tip = elbow + g.l4_m * distal;
    // The marker ball sits on a short stalk (2 mm, too thin to draw) at the end of the distal
    // link, so that from the cameras' height the link's rounded end does not hide the ball's
    // rim: a marker must be seen whole to be measured to a small fraction of a pixel.
    link_end = tip - std::min(g.l4_m, L.marker_radius_m + L.link_radius_m + 0.002) * distal;
    const Eigen::Vector3d half = Eigen::Vector3d::Constant(s.object_size_m / 2);
    box_lo = s.object_centre_m - half;
    box_hi = s.object_centre_m + half;
    marker_centre = s.object_centre_m + Eigen::Vector3d(half.x() + s.marker_standoff_m, 0, 0);
    standoff = s.marker_standoff_m;
    link1_centre = (joint2 + elbow) / 2, link2_centre = (elbow + link_end) / 2, box_centre = s.object_centre_m;
    link1_reach = (elbow - joint2).norm() / 2 + L.link_radius_m;
    link2_reach = (link_end - elbow).norm() / 2 + L.link_radius_m;
    box_reach = half.norm() + standoff;
  }
  /// Image of a link: its end points (pixels) and a radius that covers it, for a 2-D cull.
  struct Segment2d {
    Eigen::Vector2d a, b;
    double radius_px = 0;
    bool valid = false;
    /// Within radius_px (+ extra_px) of the segment.
    bool near(double x, double y, double extra_px = 0) const {
      if (!valid) return true;
      const Eigen::Vector2d p(x, y), ab = b - a;
      const double t = std::clamp((p - a).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
      const double r = radius_px + extra_px;
      return (p - (a + t * ab)).squaredNorm() <= r * r;
    }
  } seg[2];
  static Segment2d projectSegment(const CameraModel& cam, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r_m) {
    Segment2d s;
    auto pa = cam.projectPoint(a), pb = cam.projectPoint(b);
    const double za = cam.toCamera(a).z(), zb = cam.toCamera(b).z();
    if (!pa || !pb || za <= 0 || zb <= 0) return s;  // straddles the camera: no cull
    s.a = *pa, s.b = *pb;
    // The link's half-width in pixels at its nearest end, plus 2 px for distortion and edges.
    s.radius_px = r_m * cam.intrinsics().focalY_px() * std::max(cam.intrinsics().scale_x, 1.0) / std::min(za, zb) + 2.5;
    s.valid = true;
    return s;
  }
  void bound(const CameraModel& cam) {
    const Eigen::Vector3d m = Eigen::Vector3d::Constant(L.marker_radius_m), r = Eigen::Vector3d::Constant(L.link_radius_m);
    if (links) seg[0] = projectSegment(cam, joint2, elbow, L.link_radius_m), seg[1] = projectSegment(cam, elbow, link_end, L.link_radius_m);
    rect[0] = screenBox(cam, tip - m, tip + m);
    rect[1] = links ? screenBox(cam, joint2.cwiseMin(elbow) - r, joint2.cwiseMax(elbow) + r) : Rect{};
    rect[2] = links ? screenBox(cam, elbow.cwiseMin(link_end) - r, elbow.cwiseMax(link_end) + r) : Rect{};
    rect[3] = screenBox(cam, box_lo, box_hi + Eigen::Vector3d(standoff, 0, 0));
  }
  /// The per-frame half of the ray tests, for rays from `o` (the camera's centre).
  Eigen::Vector3d eye;
  SphereHit tip_hit;
  NearSphere link1_near, link2_near, box_near;
  CapsuleHit link1_hit, link2_hit;
  BoxHit box_hit;
  void from(const Eigen::Vector3d& o) {
    eye = o;
    tip_hit = SphereHit(o, tip, L.marker_radius_m);
    link1_near = NearSphere(o, link1_centre, link1_reach), link2_near = NearSphere(o, link2_centre, link2_reach);
    box_near = NearSphere(o, box_centre, box_reach);
    link1_hit = CapsuleHit(o, joint2, elbow, L.link_radius_m), link2_hit = CapsuleHit(o, elbow, link_end, L.link_radius_m);
    box_hit = BoxHit(o, box_lo, box_hi);
  }
  /// (p − centre).norm() ≤ radius, the square root taken only where the squares are too close
  /// to tell (its latency was a hot spot): away from the rim the answer is the same.
  bool onDisc(const Eigen::Vector3d& p) const {
    const double q = (p - marker_centre).squaredNorm(), r2 = L.object_marker_radius_m * L.object_marker_radius_m;
    if (q < r2 * (1 - 1e-9)) return true;
    if (q > r2 * (1 + 1e-9)) return false;
    return std::sqrt(q) <= L.object_marker_radius_m;
  }
  /// Nearest hit among the primitives in `mask` (bit i: rect i) along d from the eye (`from`).
  Hit cast(const Eigen::Vector3d& d, unsigned mask) const {
    Hit best;
    auto consider = [&](double t, int id, const Shade* shade) {
      if (t < best.t) best = {t, id, shade};
    };
    const Eigen::Vector3d& o = eye;
    if (mask & 1) consider(tip_hit(d), 0, &L.tip_marker);
    if ((mask & 2) && link1_near(d)) consider(link1_hit(d), 1, &L.finger);
    if ((mask & 4) && link2_near(d)) consider(link2_hit(d), 1, &L.finger);
    if ((mask & 8) && box_near(d)) {
      int face = -1;
      const double t = box_hit(d, face);
      if (t < best.t) {
        const Shade* shade = face == 1 ? &L.box_front : face == 5 ? &L.box_top : &L.box_side;
        int id = 2 + face;
        if (standoff == 0 && face == 1 && onDisc(o + t * d))
          shade = &L.object_marker, id = 9;
        best = {t, id, shade};
      }
      if (standoff > 0 && d.x() != 0) {  // the disc in front of the face, facing +x
        const double td = (marker_centre.x() - o.x()) / d.x();
        if (td > 0 && onDisc(o + td * d)) consider(td, 9, &L.object_marker);
      }
    }
    return best;
  }
  /// The columns of row y that any primitive's rect covers (x1 < x0: none).
  void rowSpan(int y, int& x0, int& x1) const {
    x0 = std::numeric_limits<int>::max(), x1 = -1;
    for (const Rect& r : rect)
      if (!r.empty() && y >= r.y0 && y <= r.y1) x0 = std::min(x0, r.x0), x1 = std::max(x1, r.x1);
  }
  unsigned maskAt(int x, int y) const {
    unsigned m = 0;
    for (int i = 0; i < 4; ++i)
      if (rect[i].contains(x, y)) m |= 1u << i;
    if ((m & 2) && !seg[0].near(x, y)) m &= ~2u;
    if ((m & 4) && !seg[1].near(x, y)) m &= ~4u;
    return m;
  }
};

namespace {

/// Table, pad or far background along a ray; id distinguishes them for edge detection.
const Shade& backgroundShade(const SceneLayout& L, const SceneState& s, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                             int& id) {
  if (d.z() >= 0) return id = 0, L.far;
  const Eigen::Vector3d p = o - (o.z() / d.z()) * d;
  if (std::abs(p.x() - L.table_centre_m.x()) > L.table_half_x_m || std::abs(p.y() - L.table_centre_m.y()) > L.table_half_y_m)
    return id = 0, L.far;
  if (std::abs(p.x() - s.pad_centre_m.x()) <= L.pad_half_m && std::abs(p.y() - s.pad_centre_m.y()) <= L.pad_half_m)
    return id = 2, L.pad;
  return id = 1, L.table;
}

// std::lround clamped to a byte, without the library call (a hot spot): v − ⌊v⌋ is exact, and
// a half rounds up, away from zero, as lround does.
inline std::uint8_t toByte(double v) {
  if (!(v > 0)) return 0;
  if (v >= 255) return 255;
  const int f = static_cast<int>(v);
  return static_cast<std::uint8_t>(f + (v - f >= 0.5 ? 1 : 0));
}


/// Which primitives the centre rays around (lx, ly) met: only those can show in its sub-pixels.
unsigned nearIds(const signed char* ids, int lx, int ly, int uw, int uh) {
  unsigned near = 0;
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) {
      const int nx = lx + dx, ny = ly + dy;
      if (nx < 0 || ny < 0 || nx >= uw || ny >= uh) continue;
      const int nid = ids[static_cast<std::size_t>(ny) * uw + nx];
      near |= nid < 0 ? 0u : nid == 0 ? 1u : nid == 1 ? 6u : 8u;  // sphere, links, box
    }
  return near;
}

}  // namespace

#if defined(__x86_64__) && defined(__GNUC__)
// Four at a time where the CPU has AVX (chosen at run time; the build targets plain x86-64). No
// FMA: a fused multiply-add rounds once where sensorRay rounds twice.
__attribute__((target("avx"))) int sensorRaysAvx(const Eigen::Matrix3d& R, const TsaiIntrinsics& k, const double* xd,
                                                 const double* yd, int count, Eigen::Vector3d* out) {
  const __m256d one = _mm256_set1_pd(1.0), kappa = _mm256_set1_pd(k.kappa_per_m2), f = _mm256_set1_pd(k.focal_m);
  __m256d r[3][3];
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) r[a][b] = _mm256_set1_pd(R(a, b));
  int i = 0;
  for (; i + 4 <= count; i += 4) {
    const __m256d x = _mm256_loadu_pd(xd + i), y = _mm256_loadu_pd(yd + i);
    const __m256d s = _mm256_add_pd(one, _mm256_mul_pd(kappa, _mm256_add_pd(_mm256_mul_pd(x, x), _mm256_mul_pd(y, y))));
    const __m256d v0 = _mm256_mul_pd(x, s), v1 = _mm256_mul_pd(y, s);
    __m256d d[3];  // in Eigen's order, as in sensorRays
    for (int a = 0; a < 2; ++a)
      d[a] = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(r[a][0], v0), _mm256_mul_pd(r[a][1], v1)), _mm256_mul_pd(r[a][2], f));
    d[2] = _mm256_add_pd(_mm256_mul_pd(r[2][0], v0), _mm256_add_pd(_mm256_mul_pd(r[2][1], v1), _mm256_mul_pd(r[2][2], f)));
    const __m256d z =
        _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(d[0], d[0]), _mm256_mul_pd(d[1], d[1])), _mm256_mul_pd(d[2], d[2]));
    const __m256d norm = _mm256_sqrt_pd(z);
    alignas(32) double c[3][4];
    for (int a = 0; a < 3; ++a) _mm256_store_pd(c[a], _mm256_div_pd(d[a], norm));
    for (int j = 0; j < 4; ++j) out[i + j] = Eigen::Vector3d(c[0][j], c[1][j], c[2][j]);
  }
  return i;
}
#endif

// Two at a time in SSE2 where there is SSE2: the same operations in the same order, each
// rounded the same (IEEE), so the same bits as sensorRay.
void sensorRays(const Eigen::Matrix3d& R, const TsaiIntrinsics& k, const double* xd, const double* yd, int count,
                Eigen::Vector3d* out) {
  int i = 0;
#if defined(__x86_64__) && defined(__GNUC__)
  static const bool avx = __builtin_cpu_supports("avx");
  if (avx) i = sensorRaysAvx(R, k, xd, yd, count, out);
#endif
#if defined(__SSE2__)
  const __m128d one = _mm_set1_pd(1.0), kappa = _mm_set1_pd(k.kappa_per_m2), f = _mm_set1_pd(k.focal_m);
  __m128d r[3][3];
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) r[a][b] = _mm_set1_pd(R(a, b));
  for (; i + 2 <= count; i += 2) {
    const __m128d x = _mm_loadu_pd(xd + i), y = _mm_loadu_pd(yd + i);
    const __m128d s = _mm_add_pd(one, _mm_mul_pd(kappa, _mm_add_pd(_mm_mul_pd(x, x), _mm_mul_pd(y, y))));
    const __m128d v0 = _mm_mul_pd(x, s), v1 = _mm_mul_pd(y, s);
    __m128d d[3];
    // Eigen's 3×3 product sums rows 0 and 1 (a packet) left to right, row 2 (the scalar tail) as
    // p0 + (p1 + p2); its squared norm sums left to right (test_sim_scene checks every bit).
    for (int a = 0; a < 2; ++a)
      d[a] = _mm_add_pd(_mm_add_pd(_mm_mul_pd(r[a][0], v0), _mm_mul_pd(r[a][1], v1)), _mm_mul_pd(r[a][2], f));
    d[2] = _mm_add_pd(_mm_mul_pd(r[2][0], v0), _mm_add_pd(_mm_mul_pd(r[2][1], v1), _mm_mul_pd(r[2][2], f)));
    const __m128d z = _mm_add_pd(_mm_add_pd(_mm_mul_pd(d[0], d[0]), _mm_mul_pd(d[1], d[1])), _mm_mul_pd(d[2], d[2]));
    const __m128d norm = _mm_sqrt_pd(z);
    alignas(16) double c[3][2];
    for (int a = 0; a < 3; ++a) _mm_store_pd(c[a], _mm_div_pd(d[a], norm));
    out[i] = Eigen::Vector3d(c[0][0], c[1][0], c[2][0]);
    out[i + 1] = Eigen::Vector3d(c[0][1], c[1][1], c[2][1]);
  }
#endif
  for (; i < count; ++i) out[i] = sensorRay(R, k, xd[i], yd[i]);
}

namespace {

/// Values made once per key and shared by every renderer in the process that asks for the same:
/// a batch makes hundreds of worlds of a few seeds and the same cameras, each of whose tables and
/// background would otherwise cost more than its run's frames. The last `kept` are kept. A value
/// is made outside the lock, so that two keys (two cameras' backgrounds) are made at once; a
/// second asker of the same key waits for the first's (a make that runs parallel work isolates
/// it, so that its thread never takes a task that would wait for the value it is making).
template <class Value>
class SharedByKey {
 public:
  using Shared = std::shared_ptr<const Value>;
  explicit SharedByKey(std::size_t kept) : kept_(kept) {}
  template <class Make>
  Shared get(const std::string& key, Make&& make) {
    std::promise<Shared> made;
    std::shared_future<Shared> value;
    bool mine = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (const auto& [k, v] : entries_)
        if (k == key) {
          value = v;
          break;
        }
      if (!value.valid()) {
        value = made.get_future().share(), mine = true;
        entries_.emplace_back(key, value);
        if (entries_.size() > kept_) entries_.pop_front();
      }
    }
    if (!mine) return value.get();  // made, or being made by another thread
    try {
      made.set_value(std::make_shared<const Value>(make()));
    } catch (...) {
      made.set_exception(std::current_exception());
    }
    return value.get();
  }

 private:
  std::mutex mutex_;
  std::size_t kept_;
  std::deque<std::pair<std::string, std::shared_future<Shared>>> entries_;
};

/// The bytes of values, for a key that is equal exactly when they are.
template <class... T>
std::string bytesOf(const T&... values) {
  std::string key;
  (key.append(reinterpret_cast<const char*>(&values), sizeof values), ...);
  return key;
}

}  // namespace

CameraRenderer::CameraRenderer(const SceneLayout& layout, std::uint64_t noise_seed) : layout_(layout), noise_seed_(noise_seed) {}

Image CameraRenderer::renderBackground(const CameraModel& cam, bool colour, const Eigen::Vector3d& pad_centre_m) const {
  const TsaiIntrinsics& k = cam.intrinsics();
  const int w = k.width_px, h = k.height_px, ch = colour ? 3 : 1;
  Image background(w, h, ch);
  SceneState pad_only;  // the background holds the static pad (its position is fixed per run)
  pad_only.pad_centre_m = pad_centre_m;
  const Eigen::Vector3d o = cam.pose().centre();
  std::vector<int> ids(static_cast<std::size_t>(w) * h);
  // Rows in parallel: a run's first frame (or its stage's opening) waits for this.
  auto eachRow = [h](auto&& row) {
    tbb::this_task_arena::isolate([&] {  // a waiting thread takes only these rows, not other work
      tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](const tbb::blocked_range<int>& rows) {
        for (int y = rows.begin(); y < rows.end(); ++y) row(y);
      });
    });
  };
  eachRow([&](int y) {
    for (int x = 0; x < w; ++x) backgroundShade(layout_, pad_only, o, rayDirection(cam, x, y), ids[y * w + x]);
  });
  const int n = 4;
  eachRow([&](int y) {
    for (int x = 0; x < w; ++x) {
      const int id = ids[y * w + x];
      const bool edge = (x > 0 && ids[y * w + x - 1] != id) || (x + 1 < w && ids[y * w + x + 1] != id) ||
                        (y > 0 && ids[(y - 1) * w + x] != id) || (y + 1 < h && ids[(y + 1) * w + x] != id);
      double acc[3] = {0, 0, 0};
      const int samples = edge ? n : 1;
      for (int sy = 0; sy < samples; ++sy)
        for (int sx = 0; sx < samples; ++sx) {
          const double u = edge ? x - 0.5 + (sx + 0.5) / n : x, v = edge ? y - 0.5 + (sy + 0.5) / n : y;
          int sid;
          const Shade& s = backgroundShade(layout_, pad_only, o, rayDirection(cam, u, v), sid);
          if (colour) for (int c = 0; c < 3; ++c) acc[c] += s.bgr[c];
          else acc[0] += s.grey;
        }
      const double inv = 1.0 / (samples * samples);
      for (int c = 0; c < ch; ++c) background.at(x, y, c) = toByte(acc[c] * inv);
    }
  });
  return background;
}

void CameraRenderer::prepare(const CameraModel& cam, const SceneState& state, const RenderOptions& opt) {
  const TsaiIntrinsics& k = cam.intrinsics();
  // Everything the background is made of: the camera's pose and its lens (what rayDirection
  // reads), the colour mode, the pad, and the layout's table, pad and shades.
  const SceneLayout& L = layout_;
  const std::string key = bytesOf(cam.pose().R, cam.pose().T, k.focal_m, k.scale_x, k.pitch_x_m, k.pitch_y_m, k.centre_x_px,
                                  k.centre_y_px, k.kappa_per_m2, k.width_px, k.height_px, opt.colour, state.pad_centre_m,
                                  L.table_half_x_m, L.table_half_y_m, L.table_centre_m, L.pad_half_m) +
                          bytesOf(L.table.grey, L.table.bgr, L.far.grey, L.far.bgr, L.pad.grey, L.pad.bgr);
  if (!background_ || key != background_key_) {
    static SharedByKey<Image> backgrounds(16);
    background_ = backgrounds.get(key, [&] { return renderBackground(cam, opt.colour, state.pad_centre_m); });
    background_key_ = key;
  }
  prepareNoise(opt.noise_sigma);
}

void CameraRenderer::prepareNoise(double sigma) {
  if (sigma <= 0 || sigma == scaled_sigma_) return;
  // The table in grey levels, rounded once per σ (and seed, in the process).
  static SharedByKey<NoiseTable> tables(32);
  noise_ = tables.get(bytesOf(noise_seed_, sigma), [&] { return noiseTable(noise_seed_, sigma); });
  scaled_sigma_ = sigma;
}

void CameraRenderer::render(const CameraModel& cam, const FingerKinematics& finger, const SceneState& state,
                            const RenderOptions& opt, std::uint64_t frame, Image& out) {
  const TsaiIntrinsics& k = cam.intrinsics();
  prepare(cam, state, opt);
  out = *background_;
  Primitives prims(layout_, finger, state, opt.render_finger);
  prims.bound(cam);
  prims.from(cam.pose().centre());
  Rect u{k.width_px, k.height_px, -1, -1};
  for (const Rect& r : prims.rect)
    if (!r.empty()) u = {std::min(u.x0, r.x0), std::min(u.y0, r.y0), std::max(u.x1, r.x1), std::max(u.y1, r.y1)};
  pixels_from_cache_ = 0;
  if (!u.empty()) {
    prepareRays(k, std::max(1, opt.antialias));
    // The box's cast is made of the camera and the background (their key), its own state (all
    // that Primitives derives from it) and the sub-rays' count; the layout is the renderer's own.
    const BoxCache* cache = boxCache(cam, prims, opt,
                                     background_key_ + bytesOf(prims.box_lo, prims.box_hi, prims.box_centre, prims.box_reach,
                                                               prims.marker_centre, prims.standoff, rays_n_));
    ids_.assign(static_cast<std::size_t>(u.x1 - u.x0 + 1) * (u.y1 - u.y0 + 1), -1);
    shades_.resize(ids_.size());  // read only where an id is set
    if (cache) from_cache_.assign(ids_.size(), 0);
    pixels_from_cache_ =
        drawMovingParts(View{cam, prims, u, opt, out, ids_.data(), shades_.data(), cache, cache ? from_cache_.data() : nullptr});
  }
  addNoise(out, opt.noise_sigma, frame);
}

std::size_t CameraRenderer::drawMovingParts(const View& v) const {
  // Rows in parallel (the other view is usually on the other core; this one's rows fill the
  // gap when it finishes first). Shading reads the ids of the rows around, so it waits for
  // all the centre rays.
  // Isolated: a thread waiting for the other rows takes only these, not another stage's work
  // (which it would have to finish before this frame could go on).
  const tbb::blocked_range<int> rows(v.u.y0, v.u.y1 + 1, 8);
  std::atomic<std::size_t> cached{0};
  tbb::this_task_arena::isolate([&] {
    tbb::parallel_for(rows, [&](const tbb::blocked_range<int>& r) {
      RowScratch scratch;
      castCentreRows(v, r.begin(), r.end(), scratch);
    });
    tbb::parallel_for(rows, [&](const tbb::blocked_range<int>& r) {
      RowScratch scratch;
      cached += shadeRows(v, r.begin(), r.end(), scratch);
    });
  });
  return cached;
}

const CameraRenderer::BoxCache* CameraRenderer::boxCache(const CameraModel& cam, const Primitives& prims,
                                                         const RenderOptions& opt, const std::string& key) {
  const Rect& b = prims.rect[3];
  if (b.empty()) return nullptr;
  if (box_cache_.key == key) return &box_cache_;
  const bool repeated = key == box_last_key_;
  box_last_key_ = key;
  if (!repeated) return nullptr;  // a box that moves would be drawn twice a frame
  // The box alone, over its own rect, through the same passes as a frame.
  Primitives alone = prims;
  for (int i = 0; i < 3; ++i) alone.rect[i] = Rect{};
  Image image = *background_;
  const int bw = b.x1 - b.x0 + 1, ch = image.channels;
  BoxCache& c = box_cache_;
  c.ids.assign(static_cast<std::size_t>(bw) * (b.y1 - b.y0 + 1), -1);
  std::vector<const Shade*> shades(c.ids.size());
  drawMovingParts(View{cam, alone, b, opt, image, c.ids.data(), shades.data()});
  c.values.resize(c.ids.size() * ch);
  for (int y = b.y0; y <= b.y1; ++y)
    std::copy_n(image.row(y) + b.x0 * ch, bw * ch, c.values.data() + static_cast<std::size_t>(y - b.y0) * bw * ch);
  // A pixel on the rect's border has neighbours outside it, which a frame may see and the box
  // alone did not; the image's edge has none in either.
  const int w = image.width, h = image.height;
  c.usable = {b.x0 == 0 ? 0 : b.x0 + 1, b.y0 == 0 ? 0 : b.y0 + 1, b.x1 == w - 1 ? b.x1 : b.x1 - 1, b.y1 == h - 1 ? b.y1 : b.y1 - 1};
  c.box = b;
  c.key = key;
  return &c;
}

bool CameraRenderer::View::cached(int x, int y) const {
  if (!cache || !cache->usable.contains(x, y)) return false;
  // No neighbour within the finger's cull (maskAt): neither the pixel nor a neighbour can show
  // it. A neighbour is within a pixel in x and y of it, within √2 < 1.5 px of it.
  for (int i = 0; i < 3; ++i) {
    const Rect& r = prims.rect[i];
    if (r.empty() || x < r.x0 - 1 || x > r.x1 + 1 || y < r.y0 - 1 || y > r.y1 + 1) continue;
    if (i == 0 || prims.seg[i - 1].near(x, y, 1.5)) return false;
  }
  return true;
}

void CameraRenderer::prepareRays(const TsaiIntrinsics& k, int n) {
  const TsaiIntrinsics& p = rays_intrinsics_;
  if (rays_n_ == n && p.centre_x_px == k.centre_x_px && p.centre_y_px == k.centre_y_px && p.pitch_x_m == k.pitch_x_m &&
      p.pitch_y_m == k.pitch_y_m && p.scale_x == k.scale_x && p.width_px == k.width_px && p.height_px == k.height_px)
    return;
  const int w = k.width_px, h = k.height_px;
  centre_xd_.resize(w), centre_yd_.resize(h), sub_xd_.resize(static_cast<std::size_t>(w) * n), sub_yd_.resize(static_cast<std::size_t>(h) * n);
  // The sub-sample positions as the anti-aliasing loops have always computed them.
  for (int x = 0; x < w; ++x) {
    centre_xd_[x] = sensorX(k, x);
    for (int sx = 0; sx < n; ++sx) sub_xd_[static_cast<std::size_t>(x) * n + sx] = sensorX(k, x - 0.5 + (sx + 0.5) / n);
  }
  for (int y = 0; y < h; ++y) {
    centre_yd_[y] = sensorY(k, y);
    for (int sy = 0; sy < n; ++sy) sub_yd_[static_cast<std::size_t>(y) * n + sy] = sensorY(k, y - 0.5 + (sy + 0.5) / n);
  }
  rays_intrinsics_ = k;
  rays_n_ = n;
}

void CameraRenderer::castCentreRows(const View& v, int y0, int y1, RowScratch& scratch) const {
  const Rect& u = v.u;
  const int uw = u.x1 - u.x0 + 1;
  const Eigen::Matrix3d& R = v.cam.pose().R;
  const TsaiIntrinsics& k = v.cam.intrinsics();
  for (int y = y0; y < y1; ++y) {
    int x0, x1;
    v.prims.rowSpan(y, x0, x1);  // columns outside every rect would be culled pixel by pixel
    const std::size_t row = static_cast<std::size_t>(y - u.y0) * uw - u.x0;  // + x: the pixel's index over u
    for (int x = x0; x <= x1;) {
      if (v.cached(x, y)) {  // its id from the cache, and shadeRows copies its value
        const Rect& b = v.cache->box;
        v.ids[row + x] = v.cache->ids[static_cast<std::size_t>(y - b.y0) * (b.x1 - b.x0 + 1) + (x - b.x0)];
        v.from_cache[row + x] = 1;
        ++x;
        continue;
      }
      // A run of pixels to cast: its directions first, for the same reason as the sub-rays'
      // in shadeRows (each direction is the same however many are made at once).
      int end = x;
      while (end < x1 && !v.cached(end + 1, y)) ++end;
      const int count = end - x + 1;
      scratch.dirs.resize(count);
      scratch.yd.assign(count, centre_yd_[y]);
      sensorRays(R, k, centre_xd_.data() + x, scratch.yd.data(), count, scratch.dirs.data());
      for (int c = 0; c < count; ++c, ++x) {
        const unsigned mask = v.prims.maskAt(x, y);
        if (!mask) continue;
        const Hit hit = v.prims.cast(scratch.dirs[c], mask);
        v.ids[row + x] = static_cast<signed char>(hit.id);
        v.shades[row + x] = hit.shade;
      }
    }
  }
}

std::size_t CameraRenderer::shadeRows(const View& v, int y0, int y1, RowScratch& scratch) const {
  const Rect& u = v.u;
  const int ch = v.out.channels, n = rays_n_, uw = u.x1 - u.x0 + 1, uh = u.y1 - u.y0 + 1;
  const bool colour = v.opt.colour;
  const Eigen::Matrix3d& R = v.cam.pose().R;
  const TsaiIntrinsics& k = v.cam.intrinsics();
  const signed char* ids = v.ids;
  std::size_t cached = 0;
  scratch.dirs.resize(static_cast<std::size_t>(n) * n), scratch.xd.resize(n * n), scratch.yd.resize(n * n);
  for (int y = y0; y < y1; ++y) {
    // A pixel outside every rect is background, or an edge pixel whose sub-rays test nothing
    // (all n×n of them the background's value): it is right as it is.
    int x0, x1;
    v.prims.rowSpan(y, x0, x1);
    std::uint8_t* row = v.out.row(y);
    const std::uint8_t* back = background_->row(y);
    for (int x = x0; x <= x1; ++x) {
      if (v.from_cache && v.from_cache[static_cast<std::size_t>(y - u.y0) * uw + (x - u.x0)]) {
        const Rect& b = v.cache->box;
        const std::size_t j = static_cast<std::size_t>(y - b.y0) * (b.x1 - b.x0 + 1) + (x - b.x0);
        std::copy_n(v.cache->values.data() + j * ch, ch, row + x * ch);
        ++cached;
        continue;
      }
      const std::size_t i = static_cast<std::size_t>(y - u.y0) * uw + (x - u.x0);
      const int id = ids[i];
      const int lx = x - u.x0, ly = y - u.y0;
      const bool edge = (lx > 0 && ids[i - 1] != id) || (lx + 1 < uw && ids[i + 1] != id) ||
                        (ly > 0 && ids[i - uw] != id) || (ly + 1 < uh && ids[i + uw] != id);
      if (!edge) {
        if (id < 0) continue;  // background, already there
        for (int c = 0; c < ch; ++c) row[x * ch + c] = colour ? v.shades[i]->bgr[c] : toByte(v.shades[i]->grey);
        continue;
      }
      const unsigned mask = v.prims.maskAt(x, y) & nearIds(ids, lx, ly, uw, uh);
      if (!mask) continue;  // every sub-ray shows the background
      // All the directions first: their square roots and divisions, independent of each other,
      // overlap in the pipeline instead of waiting behind the casts' branches.
      for (int sy = 0, j = 0; sy < n; ++sy)
        for (int sx = 0; sx < n; ++sx, ++j)
          scratch.xd[j] = sub_xd_[static_cast<std::size_t>(x) * n + sx], scratch.yd[j] = sub_yd_[static_cast<std::size_t>(y) * n + sy];
      sensorRays(R, k, scratch.xd.data(), scratch.yd.data(), n * n, scratch.dirs.data());
      double acc[3] = {0, 0, 0};
      for (int j = 0; j < n * n; ++j) {
        const Hit hit = v.prims.cast(scratch.dirs[j], mask);
        for (int c = 0; c < ch; ++c) acc[c] += hit.shade ? (colour ? hit.shade->bgr[c] : hit.shade->grey) : back[x * ch + c];
      }
      for (int c = 0; c < ch; ++c) row[x * ch + c] = toByte(acc[c] / (n * n));
    }
  }
  return cached;
}

namespace {

/// p[i] = clamp(p[i] + t[i], 0, 255) for a span of pixels.
template <typename T>
void addSpan(std::uint8_t* p, const T* t, std::size_t span) {
  std::size_t i = 0;
#if defined(__SSE2__)
  // 16 pixels at a time: widen to 16 bits, saturating add, saturating pack back to bytes.
  const __m128i zero = _mm_setzero_si128();
  for (; i + 16 <= span; i += 16) {
    const __m128i px = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + i));
    __m128i n_lo, n_hi;
    if constexpr (sizeof(T) == 1) {  // sign-extend the 16 noise bytes
      const __m128i n = _mm_loadu_si128(reinterpret_cast<const __m128i*>(t + i)), sign = _mm_cmpgt_epi8(zero, n);
      n_lo = _mm_unpacklo_epi8(n, sign), n_hi = _mm_unpackhi_epi8(n, sign);
    } else {
      n_lo = _mm_loadu_si128(reinterpret_cast<const __m128i*>(t + i));
      n_hi = _mm_loadu_si128(reinterpret_cast<const __m128i*>(t + i + 8));
    }
    const __m128i lo = _mm_adds_epi16(_mm_unpacklo_epi8(px, zero), n_lo);
    const __m128i hi = _mm_adds_epi16(_mm_unpackhi_epi8(px, zero), n_hi);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(p + i), _mm_packus_epi16(lo, hi));
  }
#endif
  for (; i < span; ++i) p[i] = static_cast<std::uint8_t>(std::clamp(p[i] + t[i], 0, 255));
}

/// The table from `at` over the image, as two contiguous spans (it wraps) so that the add vectorises.
template <typename T>
void addTable(std::uint8_t* p, std::size_t size, const std::vector<T>& table, std::size_t at) {
  while (size > 0) {
    const std::size_t span = std::min(size, table.size() - at);
    addSpan(p, table.data() + at, span);
    p += span, size -= span, at = 0;
  }
}

}  // namespace

CameraRenderer::NoiseTable CameraRenderer::noiseTable(std::uint64_t seed, double sigma) {
  // N(0, 1) · 256, clamped to ±8 σ, then in grey levels; in bytes when it fits (±8 σ ≤ 127):
  // half the memory to stream through per frame.
  std::mt19937_64 rng(seed ^ 0x5eedf00dULL);
  std::normal_distribution<double> n(0, 1);
  const bool bytes = 8 * sigma <= 127;
  NoiseTable t;
  (bytes ? t.bytes.resize(1 << 20) : t.wide.resize(1 << 20));
  for (std::size_t i = 0; i < (1u << 20); ++i) {
    const auto unit = static_cast<std::int16_t>(std::lround(std::clamp(n(rng), -8.0, 8.0) * 256));
    const long v = std::lround(sigma * unit / 256.0);
    if (bytes) t.bytes[i] = static_cast<std::int8_t>(v);
    else t.wide[i] = static_cast<std::int16_t>(v);
  }
  return t;
}

void CameraRenderer::addNoise(Image& out, double sigma, std::uint64_t frame) {
  if (sigma <= 0) return;
  prepareNoise(sigma);
  // Gaussian noise: the table read from a per-frame (seeded) offset.
  const std::uint64_t key = (noise_seed_ + 0x9e3779b97f4a7c15ULL * (frame + 1)) * 0xbf58476d1ce4e5b9ULL;
  const std::size_t offset = static_cast<std::size_t>(key >> 20) % noise_->size();
  if (!noise_->bytes.empty()) addTable(out.pixels.data(), out.pixels.size(), noise_->bytes, offset);
  else addTable(out.pixels.data(), out.pixels.size(), noise_->wide, offset);
}

bool CameraRenderer::visible(const CameraModel& cam, const FingerKinematics& finger, const SceneState& state,
                             const Eigen::Vector3d& point, double tolerance_m) const {
  auto px = cam.projectPoint(point);
  if (!px || !cam.inImage(*px)) return false;
  Primitives prims(layout_, finger, state, true);
  const Eigen::Vector3d o = cam.pose().centre(), d = (point - o).normalized();
  prims.from(o);
  const Hit hit = prims.cast(d, 0xF);
  return hit.t >= (point - o).norm() - tolerance_m;
}

}  // namespace rhecs::sim
