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
      for (int y = c.box.y; y < c.box.y + c.box.height; ++y)
        for (int x = c.box.x; x < c.box.x + c.box.width; ++x)
          ASSERT_EQ(fill.in(c, x, y), labels.at<int>(y - roi.y, x - roi.x) == label) << x << ", " << y;
      if (c.area_px < 3) continue;
      const ComponentLevels ours = componentLevels(grey, c.box, c.area_px, c.mu20, c.mu02, c.mu11,
                                                   [&](int x, int y) { return fill.in(c, x, y); });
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
