// The taught place file (core/include/rhecs/domain/taught_place.hpp): read back exactly, and
// refused with its line and column where it is wrong.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "rhecs/domain/taught_place.hpp"

namespace {
rhecs::TaughtPlace sample() {
  rhecs::TaughtPlace t;
  t.feature = "object_marker";
  t.pixel_px = {357.41899572257444, 252.84517823678976, 359.31981234954253, 256.65038251599418};
  t.spread_px = {0.0043, 0.0046, 0.0041, 0.0038};
  t.frames = 60, t.image_width_px = 640, t.image_height_px = 480;
  return t;
}
std::string errorOf(const std::string& text) {
  try {
    rhecs::taughtPlaceFromYaml(text, "place.yaml");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(TaughtPlaceFile, ReadsBackWhatWasWrittenExactly) {
  const rhecs::TaughtPlace t = sample(), back = rhecs::taughtPlaceFromYaml(rhecs::taughtPlaceToYaml(t), "place.yaml");
  EXPECT_EQ(back.feature, t.feature);
  EXPECT_EQ(back.pixel_px, t.pixel_px);  // to the last bit: 17 digits
  EXPECT_EQ(back.spread_px, t.spread_px);
  EXPECT_EQ(back.frames, 60);
  EXPECT_EQ(back.image_width_px, 640);
  EXPECT_EQ(back.image_height_px, 480);
}

TEST(TaughtPlaceFile, NamesTheLineAndColumnOfWhatIsWrong) {
  const std::string head = "feature: object_marker\n", tail = "frames: 60\nimage_size_px: [640, 480]\n";
  EXPECT_EQ(errorOf(head + "pixel_px: [1, 2, 3]\n" + tail), "place.yaml:2:11: pixel_px: expected a list of 4 numbers");
  EXPECT_EQ(errorOf(head + "pixel_px: [1, 2, .nan, 4]\n" + tail), "place.yaml:2:11: pixel_px: every number must be finite");
  EXPECT_EQ(errorOf(head + "pixel_px: [1, 2, 3, 481]\n" + tail), "place.yaml:2:11: pixel_px: outside the 640x480 image");
  EXPECT_EQ(errorOf(head + "pixels_px: [1, 2, 3, 4]\n" + tail).rfind("place.yaml:2:1: pixels_px: unknown key", 0), 0u);
  EXPECT_EQ(errorOf(head + "pixel_px: [1, 2, 3, 4]\nframes: 0\nimage_size_px: [640, 480]\n"),
            "place.yaml:3:9: frames: expected a whole number from 1 to 1e6");
  EXPECT_EQ(errorOf(head + tail), "place.yaml: the taught place has no 'pixel_px'");
  EXPECT_EQ(errorOf(head + "pixel_px: [1, 2, 3, 4]\n" + tail), "");
}
