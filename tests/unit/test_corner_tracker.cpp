// The XVision-style corner tracker against the renderer's ground truth: the box's top front corner
// (sim::featurePoints().object_corner), followed while the camera pans and tilts so that the whole
// image content — the corner with it — sweeps along a path at up to 5 px per frame.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <vector>

#include "blob.hpp"
#include "edge_tracker.hpp"
#include "rhecs/domain/stereo_rig.hpp"
#include "scene.hpp"

using namespace rhecs;

namespace {

/// The scene every test here renders: the finger out of the way, the box at its default place.
sim::SceneState boxScene() {
  sim::SceneState state;
  state.joints_rad = {0.1, 0.6, -0.9};
  return state;
}

/// Noise-free or noisy, `antialias`² rays per edge pixel; the finger is not drawn (it would cross
/// the corner on some poses; occlusion is not under test here).
sim::RenderOptions boxRendering(double noise_sigma, int antialias) {
  sim::RenderOptions options;
  options.noise_sigma = noise_sigma;
  options.antialias = antialias;
  options.render_finger = false;
  return options;
}

/// The user's approximate start (as initial_px): a pixel off, edges along +u and +v.
vision::Corner roughStart(const Eigen::Vector2d& truth) {
  vision::Corner corner;
  corner.position_px = truth + Eigen::Vector2d(0.7, -0.5);
  corner.edges[0].direction = {1, 0};
  corner.edges[1].direction = {0, 1};
  return corner;
}

struct PathResult {
  int frames = 0, valid = 0;
  double rms_px = 0, max_px = 0, max_motion_px = 0;
};

/// Renders camera `cam` of the default rig turned along a closed pan/tilt path (a Lissajous figure,
/// amplitudes `pan_amp_rad`, `tilt_amp_rad`), and tracks the corner frame to frame from the last
/// result, as vision.corner_tracker does. Errors are against the projected 3-D corner.
PathResult trackAlongPath(int cam, int frames, double pan_amp_rad, double tilt_amp_rad, double noise_sigma) {
  FingerKinematics finger;
  const sim::SceneState state = boxScene();
  sim::CameraRenderer renderer(sim::SceneLayout{}, 7);
  const sim::RenderOptions options = boxRendering(noise_sigma, 6);  // coverage to 1/36, well below the tolerance
  const Eigen::Vector3d corner_m = sim::featurePoints(finger, state).object_corner;

  PathResult r;
  vision::Corner corner;
  const vision::EdgeSearch search;
  Eigen::Vector2d last_truth;
  double sum_sq = 0;
  Image image;
  for (int f = 0; f < frames; ++f) {
    const double phase = 2 * std::numbers::pi * f / frames;
    const CameraModel camera(DefaultRig::intrinsics(),
                             DefaultRig::head(cam).cameraPose(pan_amp_rad * std::sin(phase), tilt_amp_rad * std::sin(2 * phase)));
    renderer.render(camera, finger, state, options, static_cast<std::uint64_t>(f), image);
    const Eigen::Vector2d truth = *camera.projectPoint(corner_m);
    if (f == 0) {
      corner = roughStart(truth);
    } else {
      r.max_motion_px = std::max(r.max_motion_px, (truth - last_truth).norm());
    }
    last_truth = truth;
    ++r.frames;
    double contrast = 0;
    const auto found = vision::trackCorner(asMat(image), corner, search, &contrast);
    if (!found) continue;  // lost: the next frame searches from the last good corner
    ++r.valid;
    corner = *found;
    const double e = (found->position_px - truth).norm();
    sum_sq += e * e;
    r.max_px = std::max(r.max_px, e);
  }
  r.rms_px = r.valid ? std::sqrt(sum_sq / r.valid) : NAN;
  return r;
}

class CornerPath : public ::testing::TestWithParam<int> {};

}  // namespace

TEST_P(CornerPath, FollowsTheBoxCornerUnbiasedAtFivePixelsPerFrame) {
  // Camera 1 sees the box's side face as a strip 2–3 px wide left of the corner (the front/side
  // edge, 25 grey levels, next to the side/table silhouette, 135, of the same polarity); camera 2
  // sees the front face's left edge against the table. In both, the corner is where the top/front
  // boundary meets the front face's left boundary.
  //
  // Tolerance: the goal is 0.1 px RMS. What limits it is the ground truth's rendering: 6×6 rays per
  // edge pixel put a near-axis edge in steps of 1/6 px, so each edge is drawn up to 1/12 px off
  // its true line (at 12×12 rays the corner is found to < 0.02 px: IsUnbiasedOnAFineRendering), and the
  // error at the vertex, where two such edges are extrapolated to from 3–15 px out, reaches about
  // twice that on a bad frame: the worst frame is allowed 0.2 px. (Measured: camera 1 0.046 px RMS,
  // 0.11 px max; camera 2 0.026 px, 0.065 px.)
  const PathResult r = trackAlongPath(GetParam(), 80, 0.034, 0.024, 0.0);
  std::printf("camera %d: %d/%d frames valid, RMS %.4f px, max %.4f px, max motion %.2f px/frame\n", GetParam() + 1, r.valid,
              r.frames, r.rms_px, r.max_px, r.max_motion_px);
  EXPECT_GT(r.max_motion_px, 4.0);  // the path does exercise the motion it claims
  EXPECT_LE(r.max_motion_px, 5.0);
  EXPECT_EQ(r.valid, r.frames);     // never lost
  EXPECT_LT(r.rms_px, 0.1);
  EXPECT_LT(r.max_px, 0.2);
}

TEST_P(CornerPath, KeepsLockWithPixelNoise) {
  // σ = 2 grey levels on the weakest edge's 25-level step: each half window averages 6 scan lines,
  // a few hundredths of a pixel per edge, more at the vertex; what must not happen is a jump to the
  // silhouette 2–3 px away, or a lost frame. (Measured: camera 1 0.084 px RMS, 0.18 px max;
  // camera 2 0.039 px, 0.11 px.)
  const PathResult r = trackAlongPath(GetParam(), 80, 0.034, 0.024, 2.0);
  std::printf("camera %d, noise 2: %d/%d frames valid, RMS %.4f px, max %.4f px\n", GetParam() + 1, r.valid, r.frames, r.rms_px,
              r.max_px);
  EXPECT_EQ(r.valid, r.frames);
  EXPECT_LT(r.rms_px, 0.2);
  EXPECT_LT(r.max_px, 0.5);
}

TEST_P(CornerPath, IsUnbiasedOnAFineRendering) {
  // The path's residual is the renderer's: with 12×12 rays per edge pixel (coverage in 1/12-px
  // steps, ±1/24 px per edge) the same start frame is found to well under the 0.1 px goal.
  FingerKinematics finger;
  const sim::SceneState state = boxScene();
  sim::CameraRenderer renderer(sim::SceneLayout{}, 7);
  const sim::RenderOptions options = boxRendering(0, 12);
  const CameraModel& camera = DefaultRig::rig().camera[GetParam()];
  Image image;
  renderer.render(camera, finger, state, options, 0, image);
  const Eigen::Vector2d truth = *camera.projectPoint(sim::featurePoints(finger, state).object_corner);
  const vision::Corner corner = roughStart(truth);
  double contrast = 0;
  auto found = vision::trackCorner(asMat(image), corner, vision::EdgeSearch{}, &contrast);
  ASSERT_TRUE(found);
  found = vision::trackCorner(asMat(image), *found, vision::EdgeSearch{}, &contrast);  // tracking, levels learned
  ASSERT_TRUE(found);
  std::printf("camera %d, 12x12 rays: error %.4f px\n", GetParam() + 1, (found->position_px - truth).norm());
  EXPECT_LT((found->position_px - truth).norm(), 0.02);
}

INSTANTIATE_TEST_SUITE_P(BothCameras, CornerPath, ::testing::Values(0, 1));

TEST(CornerTracker, ReportsACornerThatIsNotThereAsLost) {
  FingerKinematics finger;
  sim::SceneState state = boxScene();
  sim::CameraRenderer renderer(sim::SceneLayout{}, 7);
  const sim::RenderOptions options = boxRendering(2.0, 3);
  const CameraModel& camera = DefaultRig::rig().camera[0];
  const vision::EdgeSearch search;
  Image image;
  renderer.render(camera, finger, state, options, 0, image);
  const vision::Corner corner = roughStart(*camera.projectPoint(sim::featurePoints(finger, state).object_corner));
  double contrast = 0;
  const auto locked = vision::trackCorner(asMat(image), corner, search, &contrast);
  ASSERT_TRUE(locked);
  EXPECT_GT(contrast, search.min_contrast / 2);

  // The box moved 10 cm away: the windows see the bare table.
  state.object_centre_m += Eigen::Vector3d(0, 0.10, 0);
  renderer.render(camera, finger, state, options, 1, image);
  EXPECT_FALSE(vision::trackCorner(asMat(image), *locked, search, &contrast));

  // A flat image, and one where the windows would leave the image.
  const cv::Mat flat(480, 640, CV_8U, cv::Scalar(200));
  EXPECT_FALSE(vision::trackCorner(flat, *locked, search, &contrast));
  vision::Corner at_rim = *locked;
  at_rim.position_px = {2, 2};
  EXPECT_FALSE(vision::trackCorner(asMat(image), at_rim, search, &contrast));

  // Back in place: found again from the last good corner.
  state.object_centre_m -= Eigen::Vector3d(0, 0.10, 0);
  renderer.render(camera, finger, state, options, 2, image);
  const auto again = vision::trackCorner(asMat(image), *locked, search, &contrast);
  ASSERT_TRUE(again);
  EXPECT_LT((again->position_px - locked->position_px).norm(), 0.3);
}
