#include <gtest/gtest.h>

#include "engine/text.hpp"

using namespace rhecs::text;

TEST(Text, EditDistanceIsLevenshtein) {
  EXPECT_EQ(editDistance("kitten", "sitting"), 3u);
  EXPECT_EQ(editDistance("", "abc"), 3u);
  EXPECT_EQ(editDistance("same", "same"), 0u);
}

TEST(Text, ClosestMatchesUsesTheLastPartOfDottedNames) {
  std::vector<std::string> names = {"vision.threshold", "vision.colour_segment", "geometry.undistort"};
  auto close = closestMatches("treshold", names);
  ASSERT_FALSE(close.empty());
  EXPECT_EQ(close.front(), "vision.threshold");
  EXPECT_TRUE(closestMatches("completely_else", names).empty());
}

TEST(Text, QuoteListReadsAsEnglish) {
  EXPECT_EQ(quoteList({"a"}), "'a'");
  EXPECT_EQ(quoteList({"a", "b", "c"}), "'a', 'b' or 'c'");
}
