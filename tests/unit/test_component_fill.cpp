// ComponentFill and componentLevels (plugins/vision/component_fill.hpp) against OpenCV doing the
// same by its own means: the component's area, box, centroid and second moments as
// cv::connectedComponentsWithStats and cv::moments give them; its levels as the tracker read them
// before issue 16, by cv::dilate, cv::findContours + cv::drawContours, cv::erode and medians.
#include <gtest/gtest.h>

#include <algorithm>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <random>

#include "component_fill.hpp"

using namespace rhecs::vision;

namespace {

/// A noisy image of a few blobs (discs, rings, a blob with holes) on a textured surround.
cv::Mat scene(std::mt19937& rng) {
  cv::Mat im(120, 160, CV_8U, cv::Scalar(60));
  std::uniform_int_distribution<int> x(10, 150), y(10, 110), r(3, 14);
  for (int k = 0; k < 6; ++k) cv::circle(im, {x(rng), y(rng)}, r(rng), cv::Scalar(200 + k * 5), cv::FILLED);
  cv::circle(im, {80, 60}, 12, cv::Scalar(90), 3);  // a ring of another level, which may cut a blob
  std::normal_distribution<double> noise(0, 14);
  for (auto it = im.begin<std::uint8_t>(); it != im.end<std::uint8_t>(); ++it)
    *it = static_cast<std::uint8_t>(std::clamp(*it + noise(rng), 0.0, 255.0));
  return im;
}

double medianOf(std::vector<std::uint8_t> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

/// The levels as the tracker computed them with OpenCV (blob_tracker.cpp before issue 16).
ComponentLevels openCvLevels(const cv::Mat& grey, const cv::Mat& own, const cv::Rect& box) {
  ComponentLevels l;
  const cv::Moments m = cv::moments(own, true);
  const double det = (m.mu20 * m.mu02 - m.mu11 * m.mu11) / (m.m00 * m.m00);
  l.fill = det > 0 ? m.m00 / (4 * std::numbers::pi * std::sqrt(det)) : 0;
  const cv::Rect outer = cv::Rect(box.x - 6, box.y - 6, box.width + 12, box.height + 12) & cv::Rect(0, 0, grey.cols, grey.rows);
  cv::Mat in(outer.size(), CV_8U, cv::Scalar(0)), near, core;
  own.copyTo(in(box - outer.tl()));
  cv::dilate(in, near, cv::getStructuringElement(cv::MORPH_ELLIPSE, {7, 7}));
  std::vector<std::vector<cv::Point>> contour;
  cv::findContours(in.clone(), contour, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  cv::Mat filled(in.size(), CV_8U, cv::Scalar(0));
  cv::drawContours(filled, contour, -1, cv::Scalar(255), cv::FILLED);
  cv::erode(filled, core, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
  if (cv::countNonZero(core) < 4) core = filled;
  std::vector<std::uint8_t> inside, ring, steps;
  for (int y = 0; y < outer.height; ++y)
    for (int x = 0; x < outer.width; ++x) {
      const std::uint8_t g = grey.at<std::uint8_t>(outer.y + y, outer.x + x);
      if (core.at<std::uint8_t>(y, x)) inside.push_back(g);
      else if (!near.at<std::uint8_t>(y, x)) ring.push_back(g);
      if (x + 1 < outer.width && !near.at<std::uint8_t>(y, x) && !near.at<std::uint8_t>(y, x + 1))
        steps.push_back(static_cast<std::uint8_t>(std::abs(grey.at<std::uint8_t>(outer.y + y, outer.x + x + 1) - g)));
    }
  l.level = medianOf(inside), l.surround = medianOf(ring);
  l.noise = 1.4826 * medianOf(steps) / std::numbers::sqrt2;
  return l;
}

}  // namespace

TEST(ComponentFill, EveryComponentAsOpenCvLabelsItAndItsLevelsAsOpenCvsMorphologyGaveThem) {
  std::mt19937 rng(11);
  int compared = 0;
  for (int image = 0; image < 60; ++image) {
    const cv::Mat grey = scene(rng);
    const int lo = 150, hi = 255;
    // A window that cuts some components, or the whole image.
    const cv::Rect roi = image % 2 ? cv::Rect(0, 0, grey.cols, grey.rows) : cv::Rect(17, 9, 101, 83);
    cv::Mat mask, labels, stats, centroids;
    cv::inRange(grey(roi), cv::Scalar(lo), cv::Scalar(hi), mask);
    const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
    ComponentFill fill;
    fill.begin(grey.size());
    // Step 1: every pixel a seed, so that every component is found, as OpenCV labels them all.
    const std::vector<FilledComponent> found = fill.all(grey(roi), roi, grey.size(), lo, hi, 1);
    ASSERT_EQ(static_cast<int>(found.size()), n - 1) << "image " << image;
    for (const FilledComponent& c : found) {
      const int label = labels.at<int>(c.seed - roi.tl());
      ASSERT_GT(label, 0);
      EXPECT_EQ(c.area_px, stats.at<int>(label, cv::CC_STAT_AREA));
      EXPECT_EQ(c.box, cv::Rect(stats.at<int>(label, cv::CC_STAT_LEFT) + roi.x, stats.at<int>(label, cv::CC_STAT_TOP) + roi.y,
                                stats.at<int>(label, cv::CC_STAT_WIDTH), stats.at<int>(label, cv::CC_STAT_HEIGHT)));
      EXPECT_NEAR(c.centroid_px.x(), centroids.at<double>(label, 0) + roi.x, 1e-9);
      EXPECT_NEAR(c.centroid_px.y(), centroids.at<double>(label, 1) + roi.y, 1e-9);
      const cv::Mat own = labels(c.box - roi.tl()) == label;
      const cv::Moments m = cv::moments(own, true);
      EXPECT_NEAR(c.mu20, m.mu20, 1e-6 * std::max(1.0, m.mu20));
      EXPECT_NEAR(c.mu02, m.mu02, 1e-6 * std::max(1.0, m.mu02));
      EXPECT_NEAR(c.mu11, m.mu11, 1e-6 * std::max(1.0, std::abs(m.mu11)));
      const RowSpans spans = fill.spans(c);
      ASSERT_EQ(spans.top(), c.box.y);
      ASSERT_EQ(spans.rows(), c.box.height);
      ASSERT_EQ(spans.count(), c.area_px);
      for (int y = c.box.y; y < c.box.y + c.box.height; ++y)
        for (int x = c.box.x; x < c.box.x + c.box.width; ++x) {
          ASSERT_EQ(fill.in(c, x, y), labels.at<int>(y - roi.y, x - roi.x) == label) << x << ", " << y;
          ASSERT_EQ(spans.contains(x, y), labels.at<int>(y - roi.y, x - roi.x) == label) << x << ", " << y;
        }
      if (c.area_px < 3) continue;
      const ComponentLevels ours = componentLevels(grey, c.box, c.area_px, c.mu20, c.mu02, c.mu11, spans);
      const ComponentLevels theirs = openCvLevels(grey, own, c.box);
      EXPECT_NEAR(ours.fill, theirs.fill, 1e-9);
      EXPECT_EQ(ours.level, theirs.level) << "image " << image << " component at " << c.seed;
      EXPECT_EQ(ours.surround, theirs.surround);
      EXPECT_EQ(ours.noise, theirs.noise);
      ++compared;
    }
  }
  EXPECT_GT(compared, 200);  // the comparison is about many components, large and small
}

TEST(ComponentFill, AComponentOfAnEarlierSearchHasNoRunsToGive) {
  cv::Mat im(20, 20, CV_8U, cv::Scalar(0));
  im(cv::Rect(5, 5, 4, 4)).setTo(255);
  ComponentFill fill;
  fill.begin(im.size());
  const FilledComponent c = fill.fill(im, cv::Rect(0, 0, 20, 20), im.size(), 128, 255, 6, 6);
  EXPECT_EQ(fill.spans(c).count(), 16);
  fill.begin(im.size());
  EXPECT_THROW(fill.spans(c), std::logic_error);
}

/// A mask's pixels as RowSpans over `box`.
RowSpans spansOf(const cv::Mat& mask, const cv::Rect& box) {
  return RowSpans::of(box, [&](int x, int y) { return mask.at<std::uint8_t>(y, x) != 0; });
}

TEST(RowSpans, DilationErosionAndHoleFillingAreOpenCvsOnRandomShapes) {
  // Random blobs with holes, some cut by the image's edge: each operation against OpenCV's.
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> coord(-4, 44), radius(1, 9), coin(0, 3);
  const cv::Rect frame(0, 0, 40, 40);
  for (int k = 0; k < 300; ++k) {
    cv::Mat mask(40, 40, CV_8U, cv::Scalar(0));
    for (int d = 0; d < 4; ++d) cv::circle(mask, {coord(rng), coord(rng)}, radius(rng), cv::Scalar(255), cv::FILLED);
    for (int d = 0; d < coin(rng); ++d) cv::circle(mask, {coord(rng), coord(rng)}, radius(rng) / 2, cv::Scalar(0), cv::FILLED);
    // One 8-connected component, as the measurements take: the largest.
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
    if (n < 2) continue;
    int largest = 1;
    for (int i = 2; i < n; ++i)
      if (stats.at<int>(i, cv::CC_STAT_AREA) > stats.at<int>(largest, cv::CC_STAT_AREA)) largest = i;
    mask = labels == largest;
    const cv::Rect box = cv::boundingRect(mask);
    if (box.empty()) continue;
    const RowSpans own = spansOf(mask, box);
    // The 7×7 ellipse within a clip, nothing beyond it (cv::dilate's constant border).
    const cv::Rect clip = cv::Rect(box.x - 6, box.y - 6, box.width + 12, box.height + 12) & frame;
    const cv::Mat ellipse = cv::getStructuringElement(cv::MORPH_ELLIPSE, {7, 7});
    std::array<int, 7> half{};
    for (int r = 0; r < 7; ++r) half[static_cast<std::size_t>(r)] = (cv::countNonZero(ellipse.row(r)) - 1) / 2;
    cv::Mat near;
    cv::dilate(mask(clip), near, ellipse, {-1, -1}, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::Mat near_full(40, 40, CV_8U, cv::Scalar(0));
    near.copyTo(near_full(clip));
    const RowSpans ours_near = dilated(own, half, clip);
    // The 3×3 erosion, outside the set 0; and with the image's edge counting as in (cv::erode's default).
    cv::Mat padded, eroded_zero, eroded_edge;
    cv::copyMakeBorder(mask, padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::erode(padded, eroded_zero, cv::Mat());
    eroded_zero = eroded_zero(cv::Rect(1, 1, 40, 40));
    cv::erode(mask, eroded_edge, cv::Mat());
    const RowSpans ours_zero = eroded3x3(own), ours_edge = eroded3x3(own, frame);
    // Holes filled: the outer contours drawn filled.
    cv::Mat filled = mask.clone();
    std::vector<std::vector<cv::Point>> outer;
    cv::Mat work;
    cv::copyMakeBorder(mask, work, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::findContours(work, outer, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE, {-1, -1});
    cv::drawContours(filled, outer, -1, cv::Scalar(255), cv::FILLED);
    const RowSpans ours_filled = holesFilled(own, box);
    for (int y = 0; y < 40; ++y)
      for (int x = 0; x < 40; ++x) {
        ASSERT_EQ(ours_near.contains(x, y), near_full.at<std::uint8_t>(y, x) != 0) << "shape " << k << " at " << x << ", " << y;
        ASSERT_EQ(ours_zero.contains(x, y), eroded_zero.at<std::uint8_t>(y, x) != 0) << "shape " << k << " at " << x << ", " << y;
        ASSERT_EQ(ours_edge.contains(x, y), eroded_edge.at<std::uint8_t>(y, x) != 0) << "shape " << k << " at " << x << ", " << y;
        ASSERT_EQ(ours_filled.contains(x, y), filled.at<std::uint8_t>(y, x) != 0) << "shape " << k << " at " << x << ", " << y;
      }
  }
}

TEST(ComponentFill, AGridMeetsEveryComponentOfTheAreaItIsMadeFor) {
  // Discs of area ≥ 30 px anywhere: a grid of gridStepFor(30) meets each one.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> at(8, 150);
  for (int k = 0; k < 200; ++k) {
    cv::Mat im(160, 160, CV_8U, cv::Scalar(0));
    const cv::Point2d c(at(rng), at(rng));
    cv::circle(im, cv::Point(static_cast<int>(c.x * 16), static_cast<int>(c.y * 16)), static_cast<int>(std::sqrt(30 / std::numbers::pi) * 16 + 0.5),
               cv::Scalar(255), cv::FILLED, cv::LINE_8, 4);
    if (cv::countNonZero(im) < 30) continue;
    ComponentFill fill;
    fill.begin(im.size());
    EXPECT_EQ(fill.all(im, cv::Rect(0, 0, 160, 160), im.size(), 128, 255, gridStepFor(30)).size(), 1u) << c;
  }
}
