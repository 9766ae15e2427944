#pragma once
// The simulated scene and its renderer: what the two cameras see, ray-cast through the true
// camera model (lens distortion included), with anti-aliased edges and Gaussian pixel noise.
//
// The scene is high-contrast, as in the paper (§6): a light table, a dark box with a bright
// marker on its face towards the cameras, a mid-grey place pad, a dark finger with a bright
// spherical marker at its tip.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "rhecs/domain/camera_model.hpp"
#include "rhecs/domain/finger_kinematics.hpp"
#include "rhecs/domain/types.hpp"

namespace rhecs::sim {

/// Distorted sensor coordinates (metres) of a pixel column or row of a camera with Tsai's lens.
inline double sensorX(const TsaiIntrinsics& k, double u) { return (u - k.centre_x_px) * k.pitch_x_m / k.scale_x; }
inline double sensorY(const TsaiIntrinsics& k, double v) { return (v - k.centre_y_px) * k.pitch_y_m; }

/// World ray direction through the distorted sensor point (xd, yd) of a camera rotated by R.
inline Eigen::Vector3d sensorRay(const Eigen::Matrix3d& R, const TsaiIntrinsics& k, double xd, double yd) {
  const double s = 1 + k.kappa_per_m2 * (xd * xd + yd * yd);
  return (R * Eigen::Vector3d(xd * s, yd * s, k.focal_m)).normalized();
}

/// sensorRay for `count` points (xd[i], yd[i]), bit for bit, several at a time.
void sensorRays(const Eigen::Matrix3d& R, const TsaiIntrinsics& k, const double* xd, const double* yd, int count,
                Eigen::Vector3d* out);

/// World ray direction through a (continuous) pixel of a camera with Tsai's lens (the
/// simulator's true cameras); pixel centres are at integer coordinates.
inline Eigen::Vector3d rayDirection(const CameraModel& cam, double u, double v) {
  const TsaiIntrinsics& k = cam.intrinsics();
  return sensorRay(cam.pose().R, k, sensorX(k, u), sensorY(k, v));
}

struct Shade {
  float grey;
  std::array<std::uint8_t, 3> bgr;
};

/// Geometry and appearance of everything but the cameras.
struct SceneLayout {
  double table_half_x_m = 0.35, table_half_y_m = 0.35;  ///< table centred under the workspace
  Eigen::Vector2d table_centre_m{0.10, 0.0};
  double marker_radius_m = 0.006;   ///< fingertip sphere
  double link_radius_m = 0.004;     ///< finger links (capsules), thinner than the marker
  double object_marker_radius_m = 0.005;  ///< disc on the box's +x face
  double pad_half_m = 0.02;
  Shade table{200, {200, 200, 200}}, far{50, {60, 50, 50}}, pad{120, {200, 90, 40}},
      finger{35, {40, 40, 40}}, tip_marker{250, {40, 40, 240}}, box_top{95, {95, 95, 95}},
      box_front{40, {40, 40, 40}}, box_side{65, {65, 65, 65}}, object_marker{230, {60, 220, 60}};
};

/// The moving parts at one instant.
struct SceneState {
  Eigen::Vector3d joints_rad = Eigen::Vector3d::Zero();  ///< true joint readings
  Eigen::Vector3d object_centre_m{0.10, -0.03, 0.01};    ///< centre of the box
  double object_size_m = 0.02;
  double marker_standoff_m = 0;  ///< the object's marker disc stands this far in front of its +x face (a grasp tab)
  Eigen::Vector3d pad_centre_m{0.10, 0.04, 0.0};
};

/// World points of the features the simulator reports truth for.
struct FeaturePoints {
  Eigen::Vector3d fingertip, object_marker, object_corner, pad;
};
FeaturePoints featurePoints(const FingerKinematics& finger, const SceneState& s);

struct RenderOptions {
  bool colour = false;        ///< BGR instead of grey
  double noise_sigma = 2.0;   ///< grey levels
  int antialias = 3;          ///< N×N samples on edge pixels
  bool render_finger = true;  ///< the links (the tip marker is always drawn)
};

/// Renders one camera. Keeps a cache of the static background (table, pad) per camera pose.
class CameraRenderer {
 public:
  /// A pixel rectangle, corners inclusive.
  struct Rect {
    int x0 = 0, y0 = 0, x1 = -1, y1 = -1;
    bool empty() const { return x1 < x0 || y1 < y0; }
    bool contains(int x, int y) const { return x >= x0 && x <= x1 && y >= y0 && y <= y1; }
  };
  CameraRenderer(const SceneLayout& layout, std::uint64_t noise_seed);
  void render(const CameraModel& camera, const FingerKinematics& finger, const SceneState& state,
              const RenderOptions& options, std::uint64_t frame, Image& out);
  /// Makes (or finds) what render needs before the moving parts: the static background for this
  /// camera and pad, and the noise table. render does it when they change; a stage calls it when
  /// it opens, so that the first frame does not pay for them.
  void prepare(const CameraModel& camera, const SceneState& state, const RenderOptions& options);
  /// Adds the frame's Gaussian noise (seeded by the frame number) to an image.
  void addNoise(Image& out, double sigma, std::uint64_t frame);
  /// True if the first surface along the ray to `point` is within `tolerance_m` of it.
  bool visible(const CameraModel& camera, const FingerKinematics& finger, const SceneState& state,
               const Eigen::Vector3d& point, double tolerance_m) const;
  /// How many pixels of the last frame were copied from the box's cache (for tests and benchmarks).
  std::size_t pixelsFromCache() const { return pixels_from_cache_; }

 private:
  struct Primitives;
  Image renderBackground(const CameraModel& camera, bool colour, const Eigen::Vector3d& pad_centre_m) const;
  void prepareRays(const TsaiIntrinsics& k, int n);
  void prepareNoise(double sigma);
  /// The box's pixels as the box alone makes them, kept while the box stands still (it does for
  /// most of a task): a pixel whose 3×3 neighbourhood the finger's cull (maskAt) does not reach
  /// depends on nothing else, so it is copied from here instead of cast again, bit for bit the same.
  struct BoxCache {
    std::string key;  ///< the background's key, the box's state and the anti-aliasing
    Rect box;         ///< the box's rect
    Rect usable;      ///< the pixels whose whole neighbourhood is in `box` (the image's edge counts as inside)
    std::vector<signed char> ids;     ///< the centre rays' ids over `box`
    std::vector<std::uint8_t> values; ///< the pixels over `box` before noise, channels interleaved
  };
  /// One frame of one camera: the moving parts in the rect u, what their centre rays met (ids,
  /// shades over u) and, if not null, the box's cached pixels to take where nothing else reaches.
  struct View {
    const CameraModel& cam;
    const Primitives& prims;
    Rect u;
    const RenderOptions& opt;
    Image& out;
    signed char* ids;
    const Shade** shades;
    const BoxCache* cache = nullptr;
    std::uint8_t* from_cache = nullptr;  ///< over u, with a cache: 1 where the pixel is the cache's
    bool cached(int x, int y) const;
  };
  struct RowScratch {
    std::vector<Eigen::Vector3d> dirs;
    std::vector<double> xd, yd;
  };
  /// Rows [y0, y1) of the centre rays' ids and shades, then of the image.
  void castCentreRows(const View& v, int y0, int y1, RowScratch& scratch) const;
  /// ... and the pixels of rows [y0, y1); returns how many were copied from the box's cache.
  std::size_t shadeRows(const View& v, int y0, int y1, RowScratch& scratch) const;
  /// Both passes over the rows of v.u, the rows in parallel; returns the pixels copied from the cache.
  std::size_t drawMovingParts(const View& v) const;
  /// The cache of the box of `prims` for `key` (a box-only render), or null if it has no rect.
  const BoxCache* boxCache(const CameraModel& cam, const Primitives& prims, const RenderOptions& opt, const std::string& key);
  SceneLayout layout_;
  std::uint64_t noise_seed_;
  // The noise table in grey levels for scaled_sigma_, read at a random offset per frame: bytes
  // when they fit, else 16 bits. Shared by every renderer of the seed and σ in the process.
  struct NoiseTable {
    std::vector<std::int16_t> wide;
    std::vector<std::int8_t> bytes;
    std::size_t size() const { return wide.size() + bytes.size(); }
  };
  static NoiseTable noiseTable(std::uint64_t seed, double sigma);
  std::shared_ptr<const NoiseTable> noise_;
  double scaled_sigma_ = -1;
  // The static background (table, pad) of the camera last rendered, and what it was made of;
  // shared by every renderer that asks for the same in the process (a batch's runs).
  std::shared_ptr<const Image> background_;
  std::string background_key_;
  // Sensor coordinates of the pixel centres (column x, row y) and of the N×N anti-aliasing
  // sub-samples (x * N + sx, y * N + sy): the same numbers rayDirection computes, once per camera.
  std::vector<double> centre_xd_, centre_yd_, sub_xd_, sub_yd_;
  TsaiIntrinsics rays_intrinsics_;
  int rays_n_ = 0;
  // What each centre ray met in the moving parts' rectangle (kept to save allocating per frame).
  std::vector<signed char> ids_;
  std::vector<const Shade*> shades_;
  std::vector<std::uint8_t> from_cache_;
  BoxCache box_cache_;
  std::string box_last_key_;  // the box's key in the frame before: a cache is made once it repeats
  std::size_t pixels_from_cache_ = 0;
};

}  // namespace rhecs::sim
