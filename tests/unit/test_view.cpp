// What the live view gathers of a run (ViewWatcher): by port type, per finished frame, and the
// figures over time, against values given to it and against a real run's analytic signal.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "helpers.hpp"
#include "rhecs/engine/engine.hpp"
#include "view/view_watcher.hpp"

using rhecs::Packet;
using rhecs::app::view::ViewWatcher;

namespace {

rhecs::PixelFeatures featuresOf(const std::string& name, double u) {
  rhecs::StereoPoint p;
  p.name = name;
  p.at[0] = {u, 2 * u}, p.at[1] = {u + 1, 2 * u + 1};
  p.valid[0] = true;
  return {{p}};
}

/// Ports 0..5 as the engine would number them when the watcher takes each.
void offerPorts(ViewWatcher& w) {
  w.stages({"cameras", "tip", "merge", "task", "control"});
  EXPECT_TRUE(w.watches({"cameras", "images", "stereo_images"}));
  EXPECT_TRUE(w.watches({"cameras", "truth", "truth.ground_truth"}));
  EXPECT_FALSE(w.watches({"encoders", "joints", "joint_state"}));
  EXPECT_TRUE(w.watches({"tip", "features", "features.pixels"}));
  EXPECT_TRUE(w.watches({"merge", "features", "features.pixels"}));
  EXPECT_TRUE(w.watches({"task", "target", "target"}));
  EXPECT_TRUE(w.watches({"control", "status", "control_status"}));
  EXPECT_FALSE(w.watches({"control", "command", "joint_command"}));
}

}  // namespace

TEST(ViewWatcher, AFrameShowsItsImagesFeaturesTargetAndStatusAndTheTrueErrorIsTheTipsDistanceFromTheTrueGoal) {
  ViewWatcher w;
  offerPorts(w);
  EXPECT_EQ(w.imagePorts(), std::vector<std::string>{"cameras.images"});
  rhecs::GroundTruth truth;
  truth.features.push_back({"fingertip", {0.10, 0.02, 0.05}, {{320, 240}, {300, 250}}, {true, false}});
  truth.features.push_back({"object_marker", {0.07, -0.03, 0.01}, {{10, 20}, {30, 40}}, {true, true}});
  rhecs::Target target;
  target.phase = rhecs::TaskPhase::Approach;
  target.feature = "object_marker";
  target.offset_m = {0, 0, 0.02};
  rhecs::ControlStatus status;
  status.error_px = 3.5;
  status.goal_px = Eigen::Vector4d(1, 2, 3, 4);
  // The status and target before the truth: the true error needs both, in any order.
  w.output(5, 7, 0.5, Packet::of(status));
  w.output(4, 7, 0.5, Packet::of(target));
  w.output(0, 7, 0.5, Packet::of(rhecs::StereoImages{}));
  w.output(1, 7, 0.5, Packet::of(truth));
  w.output(2, 7, 0.5, Packet::of(featuresOf("fingertip", 100)));
  w.output(3, 7, 0.5, Packet::of(featuresOf("fingertip", 999)));  // the merged copy: the first wins
  EXPECT_EQ(w.latest(), nullptr) << "a frame is shown once it is done";
  w.frameDone(7);
  const auto f = w.latest();
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->index, 7u);
  EXPECT_DOUBLE_EQ(f->time_s, 0.5);
  ASSERT_EQ(f->images.size(), 1u);
  EXPECT_EQ(f->images[0].typeName(), "stereo_images");
  ASSERT_EQ(f->features.size(), 1u);
  EXPECT_EQ(f->features[0].at_px[0], Eigen::Vector2d(100, 200));
  EXPECT_TRUE(f->features[0].valid[0]);
  EXPECT_FALSE(f->features[0].valid[1]);
  ASSERT_EQ(f->truth.size(), 2u);
  EXPECT_EQ(f->truth[0].at_px[1], Eigen::Vector2d(300, 250));
  EXPECT_FALSE(f->truth[0].valid[1]);
  ASSERT_TRUE(f->status && f->status->goal_px);
  EXPECT_EQ(*f->status->goal_px, Eigen::Vector4d(1, 2, 3, 4));

  const auto series = w.seriesAfter(std::nullopt, 100);
  ASSERT_EQ(series.size(), 2u);
  EXPECT_EQ(series[0].name, "image error");
  ASSERT_EQ(series[0].points.size(), 1u);
  EXPECT_DOUBLE_EQ(series[0].points[0].value, 3.5);
  EXPECT_EQ(series[1].name, "true error");
  ASSERT_EQ(series[1].points.size(), 1u);
  // The goal: the marker's true position plus the offset, (0.07, −0.03, 0.03); the tip (0.10, 0.02, 0.05).
  EXPECT_NEAR(series[1].points[0].value, std::sqrt(0.03 * 0.03 + 0.05 * 0.05 + 0.02 * 0.02) * 1e3, 1e-9);
  EXPECT_EQ(series[1].unit, "mm");
}

TEST(ViewWatcher, FramesFinishingOutOfOrderLeaveTheNewestShownAndTheSeriesInFrameOrder) {
  ViewWatcher w("fingertip", 3);  // three points kept per series
  offerPorts(w);
  for (std::uint64_t frame : {2, 0, 1, 4, 3}) {
    rhecs::ControlStatus s;
    s.error_px = static_cast<double>(frame);
    w.output(5, frame, 0.1 * static_cast<double>(frame), Packet::of(s));
    w.frameDone(frame);
  }
  EXPECT_EQ(w.latest()->index, 4u);
  EXPECT_EQ(w.framesDone(), 5u);
  auto frames = [](const rhecs::app::view::Series& s) {
    std::vector<std::uint64_t> out;
    for (auto& p : s.points) out.push_back(p.frame);
    return out;
  };
  EXPECT_EQ(frames(w.seriesAfter(std::nullopt, 100)[0]), (std::vector<std::uint64_t>{2, 3, 4})) << "the newest three, in order";
  EXPECT_EQ(frames(w.seriesAfter(2, 100)[0]), (std::vector<std::uint64_t>{3, 4})) << "only those after frame 2";
  EXPECT_EQ(frames(w.seriesAfter(std::nullopt, 1)[0]), (std::vector<std::uint64_t>{4})) << "at most the limit, the newest";
  // A frame on which nothing watched came is counted, and shows nothing new.
  w.frameDone(5);
  EXPECT_EQ(w.framesDone(), 6u);
  EXPECT_EQ(w.latest()->index, 4u);
}

TEST(ViewWatcher, ARealRunsValuesAreItsSignalAtEachFrameAndEveryStageIsTimedOnEveryFrame) {
  // signal.sine: sin(2π · 1 Hz · t) at t = frame / 60 Hz, exactly what the stage computes.
  auto l = rhecs::test::loadText(R"(stages:
  sine:  { type: signal.sine, params: { amplitude: 1.0, frequency_hz: 1.0 } }
  noisy: { type: signal.noise, in: { in: sine.value }, params: { sigma: 0.2, seed: 7 } }
run: { frames: 120, max_in_flight: 4, rate_hz: 60 }
)");
  ASSERT_TRUE(l.ok()) << rhecs::test::allErrors(l);
  auto watcher = std::make_shared<ViewWatcher>();
  rhecs::EngineOptions options;
  options.watcher = watcher;
  rhecs::Engine engine(*l.pipeline, options);
  ASSERT_EQ(engine.run().status, rhecs::RunStatus::Completed);
  EXPECT_EQ(watcher->framesDone(), 120u);
  EXPECT_EQ(watcher->latest()->index, 119u);
  const auto series = watcher->seriesAfter(std::nullopt, 1000);
  ASSERT_EQ(series.size(), 4u);
  EXPECT_EQ(series[2].name, "sine.value");
  EXPECT_EQ(series[3].name, "noisy.out");
  ASSERT_EQ(series[2].points.size(), 120u);
  for (std::size_t k = 0; k < 120; ++k) {
    const auto& p = series[2].points[k];
    ASSERT_EQ(p.frame, k);
    EXPECT_NEAR(p.value, std::sin(2 * std::numbers::pi * static_cast<double>(k) / 60.0), 1e-12) << "frame " << k;
  }
  const auto times = watcher->stageTimes();
  ASSERT_EQ(times.size(), 2u);
  for (const auto& t : times) {
    EXPECT_EQ(t.frames, 120u) << t.name;
    EXPECT_GT(t.us.max, 0) << t.name;
    EXPECT_LE(t.us.p50, t.us.max) << t.name;
  }
}
