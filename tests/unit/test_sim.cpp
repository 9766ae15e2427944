// The simulator against its own ground truth and against analytic expectations.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <random>

#include "calibration_error.hpp"
#include "hand_model.hpp"
#include "rhecs/domain/stereo_rig.hpp"
#include "scene.hpp"
#include "world.hpp"

using namespace rhecs;
using namespace rhecs::sim;

namespace {

std::shared_ptr<SimWorld> makeWorld(std::map<std::string, ParamValue, std::less<>> overrides = {}) {
  std::map<std::string, ParamValue, std::less<>> params;
  const ResourceContract contract = SimWorld::contract();
  for (const ParamSpec& p : contract.params()) params[p.name] = *p.default_value;
  for (auto& [k, v] : overrides) params[k] = v;
  return std::make_shared<SimWorld>(Config("world", "sim.world", params, {}, RunInfo{}));
}

}  // namespace

TEST(CalibrationError, LevelsBoundEveryParameterAndTheSeedReproduces) {
  const StereoRig truth = DefaultRig::rig();
  const FingerKinematics finger;
  const Nominal none = drawNominal(truth, finger, CalibrationErrorBounds::level("none"), 3);
  EXPECT_EQ(none.rig.camera[0].pose().T, truth.camera[0].pose().T);
  EXPECT_EQ(none.finger.geometry().l3_m, finger.geometry().l3_m);
  for (const char* level : {"moderate", "large"}) {
    const CalibrationErrorBounds b = CalibrationErrorBounds::level(level);
    double worst_focal = 0, worst_centre = 0, worst_pos = 0, worst_link = 0;
    for (std::uint64_t seed = 1; seed <= 200; ++seed) {
      const Nominal n = drawNominal(truth, finger, b, seed);
      for (int i = 0; i < 2; ++i) {
        const auto &t = truth.camera[i].intrinsics(), &k = n.rig.camera[i].intrinsics();
        worst_focal = std::max(worst_focal, std::abs(k.focal_m / t.focal_m - 1));
        worst_centre = std::max(worst_centre, std::abs(k.centre_x_px - t.centre_x_px));
        EXPECT_LE(std::abs(k.kappa_per_m2 / t.kappa_per_m2 - 1), b.kappa_rel + 1e-12);
        const Eigen::Vector3d dc = n.rig.camera[i].pose().centre() - truth.camera[i].pose().centre();
        worst_pos = std::max(worst_pos, dc.cwiseAbs().maxCoeff());
        const Eigen::AngleAxisd dr(truth.camera[i].pose().R.transpose() * n.rig.camera[i].pose().R);
        EXPECT_LE(dr.angle(), std::sqrt(3.0) * b.orientation_rad + 1e-12);  // three axes, each within the bound
      }
      worst_link = std::max(worst_link, std::abs(n.finger.geometry().l3_m - finger.geometry().l3_m));
    }
    // Within the bounds, and using most of them (uniform draws over 200 seeds).
    EXPECT_LE(worst_focal, b.focal_rel + 1e-12);
    EXPECT_GT(worst_focal, 0.9 * b.focal_rel);
    EXPECT_LE(worst_centre, b.centre_px + 1e-12);
    EXPECT_GT(worst_centre, 0.9 * b.centre_px);
    EXPECT_LE(worst_pos, b.position_m + 1e-12);
    EXPECT_GT(worst_pos, 0.9 * b.position_m);
    EXPECT_LE(worst_link, b.link_m + 1e-12);
    EXPECT_GT(worst_link, 0.9 * b.link_m);
  }
  const CalibrationErrorBounds m = CalibrationErrorBounds::level("moderate"), l = CalibrationErrorBounds::level("large");
  EXPECT_DOUBLE_EQ(l.centre_px, 2 * m.centre_px);
  EXPECT_DOUBLE_EQ(m.focal_rel, 0.01);
  const Nominal a = drawNominal(truth, finger, m, 5), b = drawNominal(truth, finger, m, 5), c = drawNominal(truth, finger, m, 6);
  EXPECT_EQ(a.rig.camera[1].pose().T, b.rig.camera[1].pose().T);
  EXPECT_NE(a.rig.camera[1].pose().T, c.rig.camera[1].pose().T);
  EXPECT_THROW(CalibrationErrorBounds::level("huge"), std::invalid_argument);
}

TEST(HandModel, NeverExceedsJointOrSpeedLimitsWhateverItIsSent) {
  HandModelParams p;
  p.backlash_rad.setConstant(0.01);
  HandModel hand(p, {0, 0.6, -0.9});
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> wild(-20, 20);
  const double dt = 1.0 / p.loop_rate_hz;
  Eigen::Vector3d previous = hand.motor();
  for (int k = 0; k < 20000; ++k) {
    if (k % 37 == 0) {
      JointCommand cmd;
      cmd.mode = (k / 37) % 2 ? JointCommandMode::Velocity : JointCommandMode::Position;
      cmd.value = {wild(rng), wild(rng), wild(rng)};
      hand.command(cmd);
    }
    hand.advanceTo((k + 1) * dt);  // one 140 Hz step at a time: every step is checked
    ASSERT_TRUE(p.limits.contains(hand.motor(), 0.0)) << hand.motor().transpose();
    ASSERT_TRUE(p.limits.contains(hand.link(), 0.0));
    const Eigen::Vector3d speed = (hand.motor() - previous).cwiseAbs() / dt;
    ASSERT_TRUE((speed.array() <= p.limits.max_speed_rad_s.array() * (1 + 1e-9)).all()) << speed.transpose();
    previous = hand.motor();
  }
  JointCommand bad;
  bad.value = {0, NAN, 0};
  EXPECT_THROW(hand.command(bad), std::invalid_argument);
}

TEST(HandModel, ReachesAPositionTargetAtMaximumSpeed) {
  HandModelParams p;
  HandModel hand(p, {0, 0.6, -0.9});
  JointCommand cmd;
  cmd.value = {0.6, 0.6, -0.9};  // 0.6 rad on joint 1 at 3 rad/s: 0.2 s, 28 steps
  hand.command(cmd);
  hand.advanceTo(27.0 / 140);
  EXPECT_LT(hand.motor()[0], 0.6 - 1e-9);
  hand.advanceTo(28.0 / 140);
  EXPECT_NEAR(hand.motor()[0], 0.6, 1e-12);
  EXPECT_EQ(hand.steps(), 28u);
}

TEST(HandModel, BacklashAndEncoderNoise) {
  HandModelParams p;
  p.backlash_rad = {0.02, 0, 0};
  p.encoder_noise_rad = 0.001;
  HandModel hand(p, {0, 0.6, -0.9});
  JointCommand up;
  up.value = {0.2, 0.6, -0.9};
  hand.command(up);
  hand.advanceTo(1.0);
  EXPECT_NEAR(hand.link()[0], 0.2 - 0.01, 1e-12);  // the link trails the motor by half the dead band
  JointCommand down = up;
  down.value[0] = 0.195;  // reversing by less than the dead band does not move the link
  hand.command(down);
  hand.advanceTo(2.0);
  EXPECT_NEAR(hand.link()[0], 0.19, 1e-12);
  double sum = 0, sum_sq = 0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    hand.advanceTo(2.0 + (i + 1) / 140.0);
    const double e = hand.measured()[1] - hand.motor()[1];
    sum += e, sum_sq += e * e;
  }
  const double mean = sum / n, sd = std::sqrt(sum_sq / n - mean * mean);
  EXPECT_NEAR(mean, 0, 4 * 0.001 / std::sqrt(n));
  EXPECT_NEAR(sd, 0.001, 0.001 * 0.03);  // the sample sd's relative error is 1/sqrt(2n) = 0.5 %
}

TEST(Renderer, TheSameFrameIsBitIdenticalAndNoiseChangesFrameToFrame) {
  const StereoRig rig = DefaultRig::rig();
  const FingerKinematics finger;
  SceneState s;
  s.joints_rad = {0.1, 0.6, -0.9};
  RenderOptions opt;
  CameraRenderer a(SceneLayout{}, 7), b(SceneLayout{}, 7);
  Image x, y, z;
  a.render(rig.camera[0], finger, s, opt, 12, x);
  b.render(rig.camera[0], finger, s, opt, 12, y);
  a.render(rig.camera[0], finger, s, opt, 13, z);
  EXPECT_EQ(x.pixels, y.pixels);
  EXPECT_NE(x.pixels, z.pixels);
}

TEST(Renderer, BatchedRayDirectionsEqualRayDirectionBitForBit) {
  // The renderer computes its rays several at a time (SSE2); they must be rayDirection's exactly
  // for its images to be those of casting each ray on its own.
  StereoRig rig = DefaultRig::rig();
  CameraPose turned = rig.camera[1].pose();
  turned.R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix() * turned.R;
  CameraModel odd = rig.camera[1];
  odd.setPose(turned);
  const int n = 4;
  for (const CameraModel& cam : {rig.camera[0], rig.camera[1], odd}) {
    const TsaiIntrinsics& k = cam.intrinsics();
    std::vector<double> xd, yd;
    std::vector<Eigen::Vector3d> want;
    for (int y = 0; y < k.height_px; y += 3)
      for (int x = 0; x < k.width_px; ++x)
        for (int s = 0; s < n * n; ++s) {  // the sub-samples of the anti-aliasing
          const double u = x - 0.5 + (s % n + 0.5) / n, v = y - 0.5 + (s / n + 0.5) / n;
          xd.push_back(sensorX(k, u)), yd.push_back(sensorY(k, v)), want.push_back(rayDirection(cam, u, v));
        }
    std::vector<Eigen::Vector3d> got(want.size());
    sensorRays(cam.pose().R, k, xd.data(), yd.data(), static_cast<int>(xd.size()), got.data());
    std::size_t differ = 0;
    for (std::size_t i = 0; i < want.size(); ++i) differ += got[i] != want[i];
    EXPECT_EQ(differ, 0u) << "of " << want.size();
  }
}

namespace {

// A straightforward renderer of the tip marker and the box (the links left out), to check the
// optimised one against: every pixel's centre ray against every object, edge pixels (a
// 4-neighbour met something else) averaged over n×n rays, textbook intersections.
struct Reference {
  const CameraModel& cam;
  SceneLayout L;
  Eigen::Vector3d tip, lo, hi, disc;
  bool standoff;
  // What the ray from the camera's centre along d meets first: -1 nothing, 0 the ball, 2 + face
  // of the box (0..5 = −x, +x, −y, +y, −z, +z), 9 the disc; `grey` its shade.
  int cast(const Eigen::Vector3d& d, double& grey) const {
    const Eigen::Vector3d o = cam.pose().centre();
    double best = std::numeric_limits<double>::infinity();
    int id = -1;
    const Eigen::Vector3d oc = o - tip;
    const double b = oc.dot(d), disc2 = b * b - (oc.dot(oc) - L.marker_radius_m * L.marker_radius_m);
    if (disc2 >= 0 && -b - std::sqrt(disc2) > 0) best = -b - std::sqrt(disc2), id = 0;
    double t_in = -1e300, t_out = 1e300;
    int face = -1;
    for (int a = 0; a < 3; ++a) {
      const double t0 = (lo[a] - o[a]) / d[a], t1 = (hi[a] - o[a]) / d[a];
      if (std::min(t0, t1) > t_in) t_in = std::min(t0, t1), face = 2 * a + (t0 > t1);
      t_out = std::min(t_out, std::max(t0, t1));
    }
    if (t_in <= t_out && t_in > 0 && t_in < best) {
      best = t_in, id = 2 + face;
      if (!standoff && face == 1 && (o + t_in * d - disc).norm() <= L.object_marker_radius_m) id = 9;
    }
    const double td = (disc.x() - o.x()) / d.x();
    if (standoff && td > 0 && td < best && (o + td * d - disc).norm() <= L.object_marker_radius_m) best = td, id = 9;
    const Shade* shade[] = {&L.tip_marker, nullptr, &L.box_side, &L.box_front, &L.box_side, &L.box_side, &L.box_side, &L.box_top};
    grey = id == 9 ? L.object_marker.grey : id >= 0 ? shade[id]->grey : 0;
    return id;
  }
  Image render(const Image& background, int n) const {
    const int w = background.width, h = background.height;
    std::vector<int> ids(static_cast<std::size_t>(w) * h);
    std::vector<double> grey(ids.size());
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) ids[y * w + x] = cast(rayDirection(cam, x, y), grey[y * w + x]);
    Image out = background;
    for (int y = 1; y + 1 < h; ++y)
      for (int x = 1; x + 1 < w; ++x) {
        const int i = y * w + x, id = ids[i];
        if (ids[i - 1] == id && ids[i + 1] == id && ids[i - w] == id && ids[i + w] == id) {
          if (id >= 0) out.at(x, y) = static_cast<std::uint8_t>(std::lround(grey[i]));
          continue;
        }
        double sum = 0, g;
        for (int s = 0; s < n * n; ++s)
          sum += cast(rayDirection(cam, x - 0.5 + (s % n + 0.5) / n, y - 0.5 + (s / n + 0.5) / n), g) >= 0 ? g : background.at(x, y);
        out.at(x, y) = static_cast<std::uint8_t>(std::lround(sum / (n * n)));
      }
    return out;
  }
};

}  // namespace

TEST(Renderer, EqualsAStraightforwardFullImageRayCast) {
  const StereoRig rig = DefaultRig::rig();
  const FingerKinematics finger;
  RenderOptions opt;
  opt.noise_sigma = 0;
  opt.antialias = 4;  // as pipelines/sim_pick_place.yaml
  opt.render_finger = false;
  std::size_t differ = 0, pixels = 0;
  for (double standoff : {0.0, 0.004})
    for (int i = 0; i < 2; ++i) {
      CameraRenderer r(SceneLayout{}, 1);
      SceneLayout no_ball;  // the background alone: a ball of no size, the box out of the view
      no_ball.marker_radius_m = 0;
      SceneState away;
      away.object_centre_m = {0.3, 0.6, 0.01};
      Image background;
      CameraRenderer(no_ball, 1).render(rig.camera[i], finger, away, opt, 0, background);
      for (const Eigen::Vector3d& q : {Eigen::Vector3d(0.1, 0.6, -0.9), Eigen::Vector3d(-0.2, 0.8, -1.3)}) {
        SceneState s;
        s.joints_rad = q, s.marker_standoff_m = standoff;
        Image got;
        r.render(rig.camera[i], finger, s, opt, 0, got);
        const double half = s.object_size_m / 2;
        const Reference ref{rig.camera[i], SceneLayout{}, finger.forward(q), s.object_centre_m - Eigen::Vector3d::Constant(half),
                            s.object_centre_m + Eigen::Vector3d::Constant(half),
                            s.object_centre_m + Eigen::Vector3d(half + standoff, 0, 0), standoff > 0};
        const Image want = ref.render(background, opt.antialias);
        for (std::size_t p = 0; p < want.pixels.size(); ++p) differ += want.pixels[p] != got.pixels[p];
        pixels += want.pixels.size();
        ASSERT_NE(want.pixels, background.pixels);  // the objects are in view
      }
    }
  EXPECT_EQ(differ, 0u) << "of " << pixels << " pixels";
}

namespace {

/// The camera turned about its own vertical axis until the box's image is cut by the image's
/// left edge: the cache's rect then ends at the edge.
CameraModel turnedUntilCut(const CameraModel& cam, const SceneState& s) {
  for (double step = 0.005; step < 1.0; step += 0.005) {
    const double a = step * ((static_cast<int>(step * 200 + 0.5) % 2) ? 1 : -1);  // either way, the smaller first
    CameraPose pose = cam.pose();  // R camera → world; the centre −R·T kept
    const Eigen::Vector3d centre = pose.centre();
    pose.R = pose.R * Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
    pose.T = -pose.R.transpose() * centre;
    CameraModel turned = cam;
    turned.setPose(pose);
    double u0 = 1e9, u1 = -1e9;
    for (int i = 0; i < 8; ++i) {
      const Eigen::Vector3d c = s.object_centre_m + s.object_size_m / 2 * Eigen::Vector3d(i & 1 ? 1 : -1, i & 2 ? 1 : -1, i & 4 ? 1 : -1);
      if (auto px = turned.projectPoint(c)) u0 = std::min(u0, px->x()), u1 = std::max(u1, px->x());
    }
    if (u0 < 0 && u1 > 8) return turned;
  }
  return cam;
}

}  // namespace

TEST(Renderer, TheBoxCacheGivesTheImagesOfRenderingEachFrameAfresh) {
  // A renderer keeps the pixels of a box that stands still; a new renderer has no cache. Along a
  // finger that sweeps down over the box, away and back (and a box that moves, then stands
  // again), every frame must be the same, bit for bit, in grey and in colour, with the box's
  // image whole or cut by the image's edge.
  const StereoRig rig = DefaultRig::rig();
  const FingerKinematics finger;
  SceneState s;  // the box of pipelines/sim_pick_place.yaml, its grasp tab standing off its face
  s.object_centre_m = {0.075, -0.03, 0.015}, s.object_size_m = 0.03, s.marker_standoff_m = 0.006;
  const Eigen::Vector3d above = s.object_centre_m + Eigen::Vector3d(0.0, 0.0, 0.04);
  const Eigen::Vector3d at = s.object_centre_m + Eigen::Vector3d(0.028, 0.0, 0.0);
  const auto q_above = finger.inverseNearest(above, Eigen::Vector3d(0.1, 0.6, -0.9)).joints_rad;
  ASSERT_TRUE(q_above);
  const auto q_at = finger.inverseNearest(at, *q_above).joints_rad;
  ASSERT_TRUE(q_at);
  const Eigen::Vector3d q_away(0.1, 0.6, -0.9);
  const CameraModel cut = turnedUntilCut(rig.camera[0], s);
  ASSERT_NE(cut.pose().R, rig.camera[0].pose().R);
  for (const bool colour : {false, true})
    for (const CameraModel* cam : {&rig.camera[0], &rig.camera[1], &cut}) {
      RenderOptions opt;
      opt.colour = colour, opt.antialias = colour ? 3 : 4, opt.noise_sigma = 0;  // no clamping to hide a difference
      CameraRenderer kept(SceneLayout{}, 5);
      SceneState state = s;
      std::size_t frames_differ = 0, from_cache = 0;
      for (int f = 0; f < 40; ++f) {
        const double a = 0.5 - 0.5 * std::cos(f * M_PI / 10);  // away → at → away, twice
        state.joints_rad = f < 20 ? Eigen::Vector3d((1 - a) * q_away + a * *q_at) : Eigen::Vector3d((1 - a) * *q_above + a * *q_at);
        if (f >= 24 && f < 27) state.object_centre_m.z() += 0.002;  // lifted a little, then still
        Image got, want;
        kept.render(*cam, finger, state, opt, f, got);
        from_cache += kept.pixelsFromCache();
        CameraRenderer(SceneLayout{}, 5).render(*cam, finger, state, opt, f, want);
        frames_differ += got.pixels != want.pixels;
      }
      EXPECT_EQ(frames_differ, 0u) << (colour ? "colour" : "grey") << ", camera " << (cam == &cut ? "turned" : "");
      EXPECT_GT(from_cache, 20u * 100u);  // the cache was used (the box is ~30×30 px)
    }
}

TEST(Renderer, PixelNoiseHasTheRequestedSigma) {
  const StereoRig rig = DefaultRig::rig();
  const FingerKinematics finger;
  SceneState s;
  RenderOptions clean, noisy;
  clean.noise_sigma = 0;
  noisy.noise_sigma = 2.0;
  CameraRenderer r(SceneLayout{}, 3);
  Image a, b;
  r.render(rig.camera[0], finger, s, clean, 0, a);
  r.render(rig.camera[0], finger, s, noisy, 0, b);
  double sum = 0, sum_sq = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) {
    if (a.pixels[i] < 20 || a.pixels[i] > 235) continue;  // away from saturation
    const double d = static_cast<double>(b.pixels[i]) - a.pixels[i];
    sum += d, sum_sq += d * d, ++n;
  }
  const double mean = sum / n, sd = std::sqrt(sum_sq / n - mean * mean);
  // The noise is round(σ·N(0,1)) added to integer pixels: variance σ² + 1/12.
  EXPECT_NEAR(mean, 0, 0.02);
  EXPECT_NEAR(sd, std::sqrt(4.0 + 1.0 / 12), 0.03);
}

TEST(Renderer, TheTipMarkerIsImagedWhereTheModelProjectsIt) {
  const StereoRig rig = DefaultRig::rig();
  const FingerKinematics finger;
  RenderOptions opt;
  opt.noise_sigma = 0;
  opt.antialias = 8;
  opt.render_finger = false;  // the marker alone, so that its coverage can be read off exactly
  CameraRenderer r(SceneLayout{}, 1);
  const double marker = SceneLayout{}.tip_marker.grey;
  double worst = 0;
  for (double th1 : {-0.3, 0.0, 0.25})
    for (double th2 : {0.3, 0.7}) {
      SceneState with, without;
      with.joints_rad = {th1, th2, -1.2};
      with.object_centre_m = without.object_centre_m = {0.3, 0.3, 0.01};  // out of the way
      without.joints_rad = {1.2, 0.0, 0.0};                               // the marker far from the window
      for (int i = 0; i < 2; ++i) {
        Image a, b;
        r.render(rig.camera[i], finger, with, opt, 0, a);
        r.render(rig.camera[i], finger, without, opt, 0, b);
        const Eigen::Vector2d truth = *rig.camera[i].projectPoint(finger.forward(with.joints_rad));
        // A pixel of value v over background g is covered c = (v − g) / (marker − g).
        double sx = 0, sy = 0, sc = 0;
        for (int y = static_cast<int>(truth.y()) - 12; y <= static_cast<int>(truth.y()) + 12; ++y)
          for (int x = static_cast<int>(truth.x()) - 12; x <= static_cast<int>(truth.x()) + 12; ++x) {
            const double g = b.at(x, y), c = (a.at(x, y) - g) / (marker - g);
            sx += c * x, sy += c * y, sc += c;
          }
        worst = std::max(worst, (Eigen::Vector2d(sx / sc, sy / sc) - truth).norm());
      }
    }
  // The ball's image centroid lies within ~0.01 px of its projected centre (perspective: the
  // image of a sphere is an ellipse displaced by ~x (r/Z)²); coverage is sampled 8×8 on edge
  // pixels and rounded to grey levels. 0.05 px bounds the sum with margin.
  EXPECT_LT(worst, 0.05);
}

TEST(Renderer, AFeatureHiddenBehindTheFingerIsReportedInvisible) {
  const StereoRig rig = DefaultRig::rig();
  const FingerKinematics finger;
  SceneState s;
  s.object_centre_m = {0.07, -0.03, 0.01};  // near the hand, so that the tip can get in front of it
  const FeaturePoints f = featurePoints(finger, s);
  // Put the tip on the line from camera 1 to the box marker, 15 mm in front of the marker.
  const Eigen::Vector3d eye = rig.camera[0].pose().centre();
  const Eigen::Vector3d blocker = f.object_marker + 0.015 * (eye - f.object_marker).normalized();
  IkSolution q = finger.inverse(blocker, Elbow::Up);
  ASSERT_TRUE(q.ok()) << q.reason;
  s.joints_rad = *q.joints_rad;
  ASSERT_LT((finger.forward(s.joints_rad) - blocker).norm(), 1e-9);
  CameraRenderer r(SceneLayout{}, 1);
  EXPECT_FALSE(r.visible(rig.camera[0], finger, s, f.object_marker, 1e-3));
  EXPECT_TRUE(r.visible(rig.camera[0], finger, s, finger.forward(s.joints_rad), SceneLayout{}.marker_radius_m + 1e-3));
}

TEST(SimWorld, GraspCarriesTheBoxAndReleaseDropsIt) {
  auto world = makeWorld();
  const SimWorld::Snapshot s0 = world->snapshot();
  const FingerKinematics& finger = s0.finger;
  // Reach the top of the box, grasp, lift 3 cm, release.
  const Eigen::Vector3d top = s0.scene.object_centre_m + Eigen::Vector3d(0, 0, s0.scene.object_size_m / 2 + 0.005);
  IkSolution reach = finger.inverseNearest(top, s0.scene.joints_rad);
  ASSERT_TRUE(reach.ok()) << reach.reason;
  JointCommand cmd;
  cmd.value = *reach.joints_rad;
  world->drive(cmd, 2.0);
  cmd.grip = GripAction::Grasp;
  JointState js = world->drive(cmd, 2.1);
  EXPECT_TRUE(js.grasping);
  IkSolution lift = finger.inverseNearest(top + Eigen::Vector3d(0, 0, 0.03), *reach.joints_rad);
  ASSERT_TRUE(lift.ok());
  cmd.value = *lift.joints_rad;
  cmd.grip = GripAction::None;
  world->drive(cmd, 4.0);
  const SimWorld::Snapshot s1 = world->snapshot();
  EXPECT_NEAR(s1.scene.object_centre_m.z() - s0.scene.object_centre_m.z(), 0.03, 1e-6);
  cmd.grip = GripAction::Release;
  js = world->drive(cmd, 4.1);
  EXPECT_FALSE(js.grasping);
  EXPECT_NEAR(world->snapshot().scene.object_centre_m.z(), s0.scene.object_size_m / 2, 1e-12);
}

TEST(SimWorld, AGraspOutOfReachAttachesNothing) {
  auto world = makeWorld();
  JointCommand cmd;
  cmd.value = world->snapshot().scene.joints_rad;
  cmd.grip = GripAction::Grasp;
  EXPECT_FALSE(world->drive(cmd, 0.1).grasping);
}

TEST(SimWorld, InitialJointsOutsideTheLimitsAreRefused) {
  EXPECT_THROW(makeWorld({{"initial_joints_rad", std::vector<double>{3.0, 0, 0}}}), ConfigError);
}

TEST(HandModel, SafeStopHoldsPosition) {
  HandModel hand(HandModelParams{}, {0, 0.6, -0.9});
  JointCommand far;
  far.value = {1.0, 1.0, -2.0};
  hand.command(far);
  hand.advanceTo(0.05);
  const Eigen::Vector3d at_stop = hand.motor();
  hand.hold();
  hand.advanceTo(1.0);
  EXPECT_EQ(hand.motor(), at_stop);
}

TEST(SimWorld, PanTiltMovesTheTrueHeadsAtTheirSpeedLimit) {
  auto world = makeWorld({{"max_head_speed_rad_s", 1.0}});
  PanTiltCommand cmd;
  cmd.pan_rad[0] = 0.2;
  cmd.tilt_rad[1] = -0.3;
  world->movePanTilt(cmd, 0.1);  // 0.1 s at 1 rad/s: 0.1 rad of the way
  const SimWorld::Snapshot s = world->snapshot();
  const CameraPose expected0 = DefaultRig::head(0).cameraPose(0.1, 0.0), expected1 = DefaultRig::head(1).cameraPose(0.0, -0.1);
  EXPECT_LT((s.rig.camera[0].pose().R - expected0.R).norm(), 1e-12);
  EXPECT_LT((s.rig.camera[1].pose().R - expected1.R).norm(), 1e-12);
  world->movePanTilt(cmd, 1.0);  // then all the way
  EXPECT_LT((world->snapshot().rig.camera[0].pose().R - DefaultRig::head(0).cameraPose(0.2, 0).R).norm(), 1e-12);
  // The nominal rig is the pipeline's belief: a moving head does not update it.
  EXPECT_LT((world->nominal().rig.camera[0].pose().R - DefaultRig::head(0).cameraPose(0, 0).R).norm(), 1e-12);
  PanTiltCommand bad;
  bad.pan_rad[1] = NAN;
  EXPECT_THROW(world->movePanTilt(bad, 2.0), std::invalid_argument);
}

TEST(SimWorld, ExplicitErrorBoundsOverrideTheLevel) {
  auto exact = makeWorld({{"calibration_error", std::string("large")}, {"error_focal_rel", 0.0}, {"error_centre_px", 0.0},
                          {"error_kappa_rel", 0.0}, {"error_position_m", 0.0}, {"error_orientation_rad", 0.0},
                          {"error_link_m", 0.0}, {"error_joint_offset_rad", 0.0}});
  const SimWorld::Snapshot truth = exact->snapshot();
  EXPECT_EQ(exact->nominal().rig.camera[0].pose().T, truth.rig.camera[0].pose().T);
  auto only_centre = makeWorld({{"error_centre_px", 3.0}});  // level none, one explicit bound
  const double dc = only_centre->nominal().rig.camera[0].intrinsics().centre_x_px - truth.rig.camera[0].intrinsics().centre_x_px;
  EXPECT_GT(std::abs(dc), 0.0);
  EXPECT_LE(std::abs(dc), 3.0);
  EXPECT_EQ(only_centre->nominal().rig.camera[0].intrinsics().focal_m, truth.rig.camera[0].intrinsics().focal_m);
}

TEST(SimHand, AMillionHostileCommandsNeverTakeAJointPastItsLimits) {
  // What sim.hand does each frame (SimWorld::drive), with a million commands drawn from what a
  // broken controller could send: ordinary and wild values, huge, infinite, NaN, denormal, either
  // mode; and periods that no clock gives. Non-finite ones are refused (sim.hand's exception
  // becomes "stage 'hand' (sim.hand) failed on frame N: ..."), the rest move the joints within
  // their position limits at every 140 Hz step and within their speed limits, and the state
  // stays finite.
  auto world = makeWorld({{"backlash_rad", 0.01}});
  const JointLimits limits;
  std::mt19937_64 rng(2026);
  std::uniform_real_distribution<double> ordinary(-3, 3), wild(-1e6, 1e6);
  const double specials[] = {NAN, INFINITY, -INFINITY, 1e300, -1e300, 5e-324, -0.0};
  const double frame_s = 1.0 / 60, step_s = 1.0 / 140;
  double t = 0;
  Eigen::Vector3d previous = world->trueJoints().position_rad;
  std::uint64_t previous_steps = world->loopCounts().steps;
  int refused = 0;
  for (int k = 0; k < 1000000; ++k) {
    JointCommand cmd;
    cmd.mode = rng() % 2 ? JointCommandMode::Velocity : JointCommandMode::Position;
    for (int j = 0; j < 3; ++j) {
      const auto kind = rng() % 10;
      cmd.value[j] = kind < 6 ? ordinary(rng) : kind < 9 ? wild(rng) : specials[rng() % 7];
    }
    double period = frame_s;
    if (k % 1000 == 999) period = specials[rng() % 3] == specials[0] ? -frame_s : NAN;  // now and then, no clock's
    try {
      world->drive(cmd, t + frame_s, period);
    } catch (const std::invalid_argument&) {
      ++refused;
      ASSERT_TRUE(!cmd.value.allFinite() || !(period >= 0)) << "refused a finite command: " << cmd.value.transpose();
    }
    t += frame_s;
    const Eigen::Vector3d q = world->trueJoints().position_rad;
    ASSERT_TRUE(q.allFinite());
    ASSERT_TRUE(limits.contains(q, 0.0)) << k << ": " << q.transpose();
    // Each loop step since the last frame within the speed limit (a refused command leaves the
    // loop behind, and the next frame's runs its steps too; the link follows the motor through the
    // backlash's dead band, never faster).
    const std::uint64_t steps = world->loopCounts().steps;
    const double most = static_cast<double>(steps - previous_steps) * step_s;
    ASSERT_TRUE(((q - previous).cwiseAbs().array() <= limits.max_speed_rad_s.array() * most * (1 + 1e-9) + 1e-15).all())
        << k << ": " << (q - previous).transpose() << " in " << steps - previous_steps << " steps";
    previous = q, previous_steps = steps;
  }
  EXPECT_GT(refused, 100000);  // about one command in eight has a non-finite value
  EXPECT_LT(refused, 200000);
  // sim.hand's own counters: the loop held commands back from the limits (they were hostile).
  EXPECT_GT(world->loopCounts().position_limited + world->loopCounts().speed_limited, 0u);
}
