// The vision model against analytic truth (synthetic discs) and the renderer's ground truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "blob.hpp"
#include "blob_tracker.hpp"
#include "rhecs/domain/stereo_rig.hpp"
#include "rim_fit.hpp"
#include "scene.hpp"

using namespace rhecs;

namespace {

/// A disc of `level` on `background`, each pixel the exact-enough coverage (32×32 samples).
cv::Mat syntheticDisc(const Eigen::Vector2d& centre, double rx, double ry, int level, int background) {
  cv::Mat im(64, 64, CV_8U, cv::Scalar(background));
  for (int y = 0; y < im.rows; ++y)
    for (int x = 0; x < im.cols; ++x) {
      int in = 0;
      for (int sy = 0; sy < 32; ++sy)
        for (int sx = 0; sx < 32; ++sx) {
          const double dx = (x - 0.5 + (sx + 0.5) / 32 - centre.x()) / rx, dy = (y - 0.5 + (sy + 0.5) / 32 - centre.y()) / ry;
          in += dx * dx + dy * dy <= 1;
        }
      im.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(std::lround(background + (level - background) * in / 1024.0));
    }
  return im;
}

vision::BlobRules fingertipRules(vision::CentreMethod method) {
  vision::BlobRules r;
  r.intensity_min = 241;
  r.component.min_area_px = 20;
  r.component.centre = method;
  return r;
}

/// Camera 1 of the default rig turned by (pan, tilt), so that the workspace lands elsewhere in the image.
CameraModel turnedCamera(double pan_rad, double tilt_rad) {
  return CameraModel(DefaultRig::intrinsics(), DefaultRig::head(0).cameraPose(pan_rad, tilt_rad));
}

}  // namespace

TEST(RimFit, FindsTheCentreOfAnAntiAliasedDiscAndEllipse) {
  // Exact coverage, rounded to grey levels: the rim fit is unbiased to well under 0.01 px for a
  // disc, and (fitting five parameters) for an ellipse elongated as a ball is 25° off axis.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> frac(0, 1);
  double worst_disc = 0, worst_ellipse = 0;
  for (int i = 0; i < 20; ++i) {
    const Eigen::Vector2d c(31 + frac(rng), 32 + frac(rng));
    const cv::Mat disc = syntheticDisc(c, 6.4, 6.4, 250, 200);
    const auto a = vision::fitRim(disc, c.array().round(), 6.0, Eigen::Vector3d(250, 0, 0));
    ASSERT_TRUE(a);
    worst_disc = std::max(worst_disc, (a->centre_px - c).norm());
    EXPECT_NEAR(a->semi_axes_px.x(), 6.4, 0.1);
    const cv::Mat ellipse = syntheticDisc(c, 7.0, 6.4, 250, 35);
    const auto b = vision::fitRim(ellipse, c.array().round(), 6.5, Eigen::Vector3d(250, 0, 0));
    ASSERT_TRUE(b);
    worst_ellipse = std::max(worst_ellipse, (b->centre_px - c).norm());
  }
  // Grey levels are rounded: ±0.5 in a step of 50 moves a rim point by up to 0.01 px.
  EXPECT_LT(worst_disc, 0.02);
  EXPECT_LT(worst_ellipse, 0.02);
}

TEST(RimFit, IgnoresTheSideOfTheRimThatTouchesSomethingElse) {
  // A dark bar (the finger) 7 px wide cutting ~1 px into the top of the rim: the runs there
  // are dropped (their backgrounds differ from their neighbours', or they sit off the circle
  // the others agree on), and the centre stays within 0.02 px.
  const Eigen::Vector2d c(31.3, 32.6);
  cv::Mat im = syntheticDisc(c, 6.5, 6.5, 250, 200);
  for (int y = 0; y < 27; ++y)
    for (int x = 28; x < 35; ++x) im.at<std::uint8_t>(y, x) = std::min<std::uint8_t>(im.at<std::uint8_t>(y, x), 35);
  const auto fit = vision::fitRim(im, {31, 33}, 6.3, Eigen::Vector3d(250, 0, 0));
  ASSERT_TRUE(fit);
  EXPECT_LT((fit->centre_px - c).norm(), 0.02);
  EXPECT_LT(fit->runs_used, fit->runs_read);
}

TEST(RimFit, SaysNothingWithoutARim) {
  const cv::Mat flat(64, 64, CV_8U, cv::Scalar(200));
  EXPECT_FALSE(vision::fitRim(flat, {32, 32}, 6, Eigen::Vector3d(250, 0, 0)));
  // Cut by the image's border: no centre rather than a biased one.
  const cv::Mat disc = syntheticDisc({-1, 32}, 6, 6, 250, 200);
  EXPECT_FALSE(vision::fitRim(disc, {0, 32}, 6, Eigen::Vector3d(250, 0, 0)));
}

TEST(FingertipCentre, NoiseFreeBiasIsUnderFiveHundredthsOfAPixelAnywhereInTheImage) {
  // The rendered fingertip ball, noise-free, with the finger's dark link touching it: the camera
  // is turned so that the ball lands all over the image (to 40 px from the border). Goal: bias
  // ≤ 0.05 px everywhere. The renderer samples edge pixels 6×6 here: at its 3×3 default, coverage
  // is quantised to 1/9 and that alone moves a rim point by up to 0.06 px.
  const FingerKinematics finger;
  sim::CameraRenderer renderer(sim::SceneLayout{}, 1);
  sim::RenderOptions opt;
  opt.noise_sigma = 0;
  opt.antialias = 6;
  const auto rules = fingertipRules(vision::CentreMethod::RimFit);
  double worst = 0, worst_moments = 0;
  int n = 0;
  for (double pan : {-0.26, -0.13, 0.0, 0.13, 0.26})
    for (double tilt : {-0.18, -0.09, 0.0, 0.09, 0.18})
      for (const Eigen::Vector3d& q : {Eigen::Vector3d(0.0, 0.6, -0.9), Eigen::Vector3d(0.3, 0.9, -1.4)}) {
        const CameraModel cam = turnedCamera(pan, tilt);
        sim::SceneState s;
        s.joints_rad = q;
        const auto truth = cam.projectPoint(finger.forward(q));
        if (!truth || truth->x() < 40 || truth->y() < 40 || truth->x() > 600 || truth->y() > 440) continue;
        Image im;
        renderer.render(cam, finger, s, opt, 0, im);
        const cv::Mat m = asMat(im);
        const auto found = vision::findBlob(m, {0, 0, m.cols, m.rows}, rules);
        ASSERT_TRUE(found) << "pan " << pan << " tilt " << tilt;
        worst = std::max(worst, (found->centre_px - *truth).norm());
        if (getenv("RHECS_TEST_VERBOSE"))
          printf("pan %+.2f tilt %+.2f q %.1f: truth %6.1f %6.1f error %.3f px\n", pan, tilt, q[0], truth->x(), truth->y(),
                 (found->centre_px - *truth).norm());
        const auto moments = vision::findBlob(m, {0, 0, m.cols, m.rows}, fingertipRules(vision::CentreMethod::Moments));
        worst_moments = std::max(worst_moments, (moments->centre_px - *truth).norm());
        ++n;
      }
  EXPECT_GE(n, 25);  // of 50: the rest fall outside the image or its 40 px border
  EXPECT_LT(worst, 0.05);
  // The reason for the rim fit: the moments are biased towards the finger where it touches.
  EXPECT_GT(worst_moments, worst);
  RecordProperty("worst_rim_fit_px", std::to_string(worst));
  RecordProperty("worst_moments_px", std::to_string(worst_moments));
}

TEST(FingertipCentre, NoiseStdMatchesFirstOrderPropagation) {
  // Theory: for independent pixel noise of std σ, to first order the centre's covariance is
  // σ² Σᵢ (∂c/∂Iᵢ)(∂c/∂Iᵢ)ᵀ over the pixels Iᵢ the estimate depends on. The derivatives are
  // taken on the noise-free image by central differences (±3 grey levels, where the estimate
  // is linear: it sums coverage along pixel runs). Measured: the std over 300 frames of σ = 2
  // noise (the renderer's, which adds round(σ N(0,1)), variance σ² + 1/12). Goal: within 50 %.
  const FingerKinematics finger;
  const CameraModel cam = DefaultRig::rig().camera[0];
  sim::CameraRenderer renderer(sim::SceneLayout{}, 7);
  sim::SceneState s;
  s.joints_rad = {0.1, 0.6, -0.9};
  sim::RenderOptions opt;
  opt.noise_sigma = 0;
  Image clean;
  renderer.render(cam, finger, s, opt, 0, clean);
  const auto rules = fingertipRules(vision::CentreMethod::RimFit);
  const cv::Mat m0 = asMat(clean);
  const auto c0 = vision::findBlob(m0, {0, 0, m0.cols, m0.rows}, rules);
  ASSERT_TRUE(c0);
  const cv::Rect window(static_cast<int>(c0->centre_px.x()) - 24, static_cast<int>(c0->centre_px.y()) - 24, 49, 49);
  Eigen::Matrix2d jjt = Eigen::Matrix2d::Zero();
  cv::Mat work = m0.clone();
  for (int y = window.y + 8; y < window.y + window.height - 8; ++y)
    for (int x = window.x + 8; x < window.x + window.width - 8; ++x) {
      const std::uint8_t v = m0.at<std::uint8_t>(y, x);
      const int up = std::min(v + 3, 255), down = std::max(v - 3, 0);
      work.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(up);
      const auto a = vision::findBlob(work, window, rules);
      work.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(down);
      const auto b = vision::findBlob(work, window, rules);
      work.at<std::uint8_t>(y, x) = v;
      ASSERT_TRUE(a && b);
      const Eigen::Vector2d d = (a->centre_px - b->centre_px) / (up - down);
      jjt += d * d.transpose();
    }
  const double variance = 4.0 + 1.0 / 12;
  const Eigen::Vector2d theory = (variance * jjt.diagonal()).cwiseSqrt();

  opt.noise_sigma = 2;
  Eigen::Vector2d sum = Eigen::Vector2d::Zero(), sum_sq = Eigen::Vector2d::Zero();
  const int frames = 300;
  for (int f = 0; f < frames; ++f) {
    Image noisy;
    renderer.render(cam, finger, s, opt, static_cast<std::uint64_t>(f), noisy);
    const auto c = vision::findBlob(asMat(noisy), window, rules);
    ASSERT_TRUE(c) << "frame " << f;
    sum += c->centre_px, sum_sq += c->centre_px.cwiseProduct(c->centre_px);
  }
  const Eigen::Vector2d mean = sum / frames;
  const Eigen::Vector2d measured = (sum_sq / frames - mean.cwiseProduct(mean)).cwiseSqrt();
  for (int k = 0; k < 2; ++k) {
    EXPECT_GT(measured[k], 0.5 * theory[k]) << "axis " << k << " theory " << theory[k];
    EXPECT_LT(measured[k], 1.5 * theory[k]) << "axis " << k << " theory " << theory[k];
  }
  RecordProperty("theory_px", std::to_string(theory.x()) + " " + std::to_string(theory.y()));
  RecordProperty("measured_px", std::to_string(measured.x()) + " " + std::to_string(measured.y()));
  // The noise does not bias the centre either: the mean stays within 3 standard errors.
  EXPECT_LT((mean - c0->centre_px).norm(), 3 * theory.norm() / std::sqrt(frames) + 0.005);
}

TEST(BlobRules, PositionRulesPickAmongBlobsOfTheSameIntensity) {
  // Three bright discs on a grey ground: a big one in the middle, a small one high and left, a
  // small one low and right. Each rule picks its disc (to 0.05 px: moments of exact coverage),
  // in both the grid-seeded path and OpenCV's (with an opening), a region narrows the search and
  // a tracker keeps the disc it follows.
  cv::Mat im(120, 160, CV_8U, cv::Scalar(100));
  const Eigen::Vector2d big(80.3, 60.6), high_left(30.2, 20.7), low_right(130.6, 100.4);
  for (const auto& [c, r] : {std::pair{big, 9.0}, std::pair{high_left, 5.0}, std::pair{low_right, 5.0}}) {
    // Drawn in a 64×64 tile around (32 + fraction), its middle 32×32 pasted so the centre lands on c.
    const Eigen::Vector2d whole = c.array().floor(), in_tile = c - whole + Eigen::Vector2d(32, 32);
    const cv::Mat disc = syntheticDisc(in_tile, r, r, 250, 100);
    disc(cv::Rect(16, 16, 32, 32)).copyTo(im(cv::Rect(static_cast<int>(whole.x()) - 16, static_cast<int>(whole.y()) - 16, 32, 32)));
  }
  for (int open_radius : {0, 1}) {
    vision::BlobRules rules;
    rules.intensity_min = 200;
    rules.component.open_radius_px = open_radius;
    auto found = [&](vision::Pick pick, const cv::Rect& roi) {
      rules.component.pick = pick;
      const auto b = vision::findBlob(im, roi, rules);
      return b ? b->centre_px : Eigen::Vector2d(-1, -1);
    };
    const cv::Rect all(0, 0, im.cols, im.rows);
    EXPECT_LT((found(vision::Pick::Largest, all) - big).norm(), 0.05) << open_radius;
    EXPECT_LT((found(vision::Pick::Highest, all) - high_left).norm(), 0.05) << open_radius;
    EXPECT_LT((found(vision::Pick::Leftmost, all) - high_left).norm(), 0.05) << open_radius;
    EXPECT_LT((found(vision::Pick::Lowest, all) - low_right).norm(), 0.05) << open_radius;
    EXPECT_LT((found(vision::Pick::Rightmost, all) - low_right).norm(), 0.05) << open_radius;
    EXPECT_LT((found(vision::Pick::Largest, cv::Rect(100, 70, 60, 50)) - low_right).norm(), 0.05) << open_radius;
    // Tracking: the component under the last position, whatever the pick rule says; the rule
    // again where that position is on the ground.
    rules.component.pick = vision::Pick::Largest;
    const auto tracked = vision::findBlob(im, all, rules, Eigen::Vector2d(31.4, 19.6));
    ASSERT_TRUE(tracked);
    EXPECT_LT((tracked->centre_px - high_left).norm(), 0.05) << open_radius;
    const auto lost = vision::findBlob(im, all, rules, Eigen::Vector2d(60, 100));
    ASSERT_TRUE(lost);
    EXPECT_LT((lost->centre_px - big).norm(), 0.05) << open_radius;
  }
}

namespace {

/// Discs of exact coverage (16×16 samples a pixel) on a 128×96 image of `background`: each
/// (centre, radius, level); a level may vary across the disc by `gradient` grey levels per pixel
/// along u (an unevenly lit marker).
cv::Mat discs(const std::vector<std::tuple<Eigen::Vector2d, double, double>>& ds, int background, double gradient = 0) {
  cv::Mat im(96, 128, CV_8U, cv::Scalar(background));
  for (const auto& [c, r, level] : ds)
    for (int y = static_cast<int>(c.y() - r) - 1; y <= static_cast<int>(c.y() + r) + 1; ++y)
      for (int x = static_cast<int>(c.x() - r) - 1; x <= static_cast<int>(c.x() + r) + 1; ++x) {
        int in = 0;
        for (int sy = 0; sy < 16; ++sy)
          for (int sx = 0; sx < 16; ++sx) {
            const double dx = x - 0.5 + (sx + 0.5) / 16 - c.x(), dy = y - 0.5 + (sy + 0.5) / 16 - c.y();
            in += dx * dx + dy * dy <= r * r;
          }
        const double l = level + gradient * (x - c.x());
        im.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(std::lround(background + (l - background) * in / 256.0));
      }
  return im;
}

}  // namespace

TEST(BlobTracker, FollowsASmallDotPastALargerBlobNeverSimplyTheLargest) {
  // The swap of issue 13, built: a small dot (radius 3) moving 10 px per frame along u passes a
  // larger blob (radius 6) 16 px below its path. The tracker, started at the small dot, stays on
  // it in every frame: within 0.15 px of its true centre (the exact-coverage disc's; the region
  // centroid of a disc of radius 3 is quantised to its pixels by up to ~0.1 px).
  vision::BlobTracker t{vision::BlobTrackerRules{}};
  const Eigen::Vector2d large(64, 60);
  for (int k = 0; k < 10; ++k) {
    const Eigen::Vector2d small(18.3 + 10 * k, 44.2);
    const cv::Mat im = discs({{small, 3.0, 230}, {large, 6.0, 240}}, 40);
    const vision::TrackResult r = k == 0 ? t.start(im, {18, 44}) : t.track(im);
    ASSERT_TRUE(r.found) << "frame " << k << ": " << r.lost_reason;
    EXPECT_LT((r.blob.centre_px - small).norm(), 0.15) << "frame " << k;
  }
}

TEST(BlobTracker, LearnsItsWindowFromTheBlobAndFollowsIlluminationDrift) {
  // A dot at 200 on 60 learns a window from the midway threshold (130) up; the light then falls
  // 4 % a frame for 20 frames (to 44 % at the end: dot 88 on 26, below the first window's
  // threshold), and the window follows: found in every frame, within 0.1 px (the region centroid's
  // quantisation at radius 5).
  vision::BlobTracker t{vision::BlobTrackerRules{}};
  const Eigen::Vector2d c(50.3, 40.6);
  for (int k = 0; k <= 20; ++k) {
    const double light = 1.0 - 0.028 * k;
    const cv::Mat im = discs({{c, 5.0, 200 * light}}, static_cast<int>(std::lround(60 * light)));
    const vision::TrackResult r = k == 0 ? t.start(im, {50, 41}) : t.track(im);
    ASSERT_TRUE(r.found) << "frame " << k << ": " << r.lost_reason;
    EXPECT_LT((r.blob.centre_px - c).norm(), 0.1) << "frame " << k;
    if (k == 0) {
      EXPECT_NEAR(t.window().first, 131, 2);
    }
  }
  EXPECT_LT(t.window().first, 100);
}

TEST(BlobTracker, ReportsWhyItLostTheBlob) {
  // A dot replaced by a ring of the same size (a marker seen edge-on, or a reflection): the ring
  // fails the fill test and the reason says so; no dot at initial_px: said so.
  vision::BlobTracker t{vision::BlobTrackerRules{}};
  const Eigen::Vector2d c(60, 48);
  ASSERT_TRUE(t.start(discs({{c, 6.0, 220}}, 40), {60, 48}).found);
  cv::Mat ring = discs({{c, 7.0, 220}}, 40);
  cv::Mat hole = discs({{c, 5.0, 40}}, 220);
  ring = cv::min(ring, hole);
  const vision::TrackResult r = t.track(ring);
  EXPECT_FALSE(r.found);
  EXPECT_NE(r.lost_reason.find("fill"), std::string::npos) << r.lost_reason;
  vision::BlobTracker u{vision::BlobTrackerRules{}};
  const vision::TrackResult none = u.start(cv::Mat(96, 128, CV_8U, cv::Scalar(40)), {60, 48});
  EXPECT_FALSE(none.found);
  EXPECT_NE(none.lost_reason.find("no blob at initial_px"), std::string::npos) << none.lost_reason;
}

TEST(BlobTracker, FirstDetectionAtHighNoiseFindsTheMarkerNotTableNoise) {
  // The pick-and-place scene at pixel noise σ = 24, drawn: a 640×480 table at 200, the box's dark
  // face (40, 48×48 px) and on it the marker, a disc of radius 4.5 px at 230. A quarter of the
  // table's raw pixels fall in the marker's hand-set window 215–240, and its largest component
  // there is table noise, which is what the stage's first detection used to start from. The
  // start without a seed finds the marker (to 1 px, the truth the disc drawn; moments on σ = 24
  // pixels) and learns its window from it.
  const Eigen::Vector2d marker(286.3, 256.6);
  cv::Mat im(480, 640, CV_8U, cv::Scalar(200));
  im(cv::Rect(262, 232, 48, 48)).setTo(40);
  const cv::Mat disc = discs({{Eigen::Vector2d(64.3, 48.6), 4.5, 230}}, 40);
  disc(cv::Rect(48, 32, 32, 32)).copyTo(im(cv::Rect(270, 240, 32, 32)));
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0, 24);
  for (auto it = im.begin<std::uint8_t>(); it != im.end<std::uint8_t>(); ++it)
    *it = static_cast<std::uint8_t>(std::clamp(std::lround(*it + noise(rng)), 0L, 255L));

  vision::BlobRules window;
  window.intensity_min = 215, window.intensity_max = 240;
  window.component.min_area_px = 20;
  window.component.centre = vision::CentreMethod::Moments;
  const cv::Rect all(0, 0, im.cols, im.rows);
  const auto picked = vision::findBlob(im, all, window);
  ASSERT_TRUE(picked);
  EXPECT_GT((picked->centre_px - marker).norm(), 20) << "the scene no longer shows the failure";

  vision::BlobTrackerRules rules;
  rules.shape.min_area_px = 20;
  rules.centre = vision::CentreMethod::Moments;
  vision::BlobTracker from_pick{rules};
  const vision::TrackResult old = from_pick.start(im, *picked, 215, 240);
  EXPECT_TRUE(!old.found || (old.blob.centre_px - marker).norm() > 20);

  vision::BlobTracker t{rules};
  const vision::TrackResult r = t.startSearch(im, all, 215, 240);
  ASSERT_TRUE(r.found) << r.lost_reason;
  EXPECT_LT((r.blob.centre_px - marker).norm(), 1.0) << r.blob.centre_px.transpose();
  EXPECT_LT(t.window().first, 160);  // learned midway between the face (40) and the marker (230)
  const vision::TrackResult next = t.track(im);
  ASSERT_TRUE(next.found) << next.lost_reason;
  EXPECT_LT((next.blob.centre_px - marker).norm(), 1.0);
}

TEST(BlobTracker, AHandSetWindowTheNoiseOverflowsIsLearnedInstead) {
  // The fingertip's ball (250, radius 5 px) on the table (200) in its hand-set window 241–255: at
  // σ = 2 the window is kept; at σ = 24 the noisy pixels, clipped at 255, average ~243 and the
  // window's component is ragged, so the window is learned from the ball and its surround, and
  // the ball is found in every one of 30 frames of fresh noise, to 1 px (the drawn disc).
  const Eigen::Vector2d ball(60.4, 47.7);
  const cv::Mat clean = discs({{ball, 5.0, 250}}, 200);
  vision::BlobTrackerRules rules;
  rules.level = vision::Level::Window;
  rules.intensity_min = 241, rules.intensity_max = 255;
  rules.shape.min_area_px = 20;
  std::mt19937 rng(11);
  for (const double sigma : {2.0, 24.0}) {
    std::normal_distribution<double> noise(0, sigma);
    auto noisy = [&] {
      cv::Mat im = clean.clone();
      for (auto it = im.begin<std::uint8_t>(); it != im.end<std::uint8_t>(); ++it)
        *it = static_cast<std::uint8_t>(std::clamp(std::lround(*it + noise(rng)), 0L, 255L));
      return im;
    };
    vision::BlobTracker t{rules};
    for (int k = 0; k < 30; ++k) {
      const vision::TrackResult r = k == 0 ? t.start(noisy(), {60, 48}) : t.track(noisy());
      ASSERT_TRUE(r.found) << "σ " << sigma << ", frame " << k << ": " << r.lost_reason;
      EXPECT_LT((r.blob.centre_px - ball).norm(), 1.0) << "σ " << sigma << ", frame " << k;
    }
    if (sigma < 10) EXPECT_EQ(t.window().first, 241);
    else EXPECT_LT(t.window().first, 241);
  }
}
