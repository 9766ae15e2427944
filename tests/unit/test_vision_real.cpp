// The blob tracker on a real image sequence (Debian's visp-images-data: mire-2, 501 frames of
// 384×288, a dark target with five bright dots, one large and four small, moving 6–15 px per
// frame under uneven light). The independent truth is ViSP's vpDot2 run on the same frames
// (where ViSP is installed; CI installs it), and for the lost-and-found case, the tracker's own
// track of the untouched sequence (a round trip: blanking a dot for a few frames must not move
// the track once it is found again).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "blob_tracker.hpp"
#ifdef RHECS_HAVE_VISP
#include "../bench/visp_dot2.hpp"
#endif

using namespace rhecs;

namespace {

/// A binary PGM (P5, 8 bit) image.
cv::Mat readPgm(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string magic;
  int w = 0, h = 0, max = 0;
  in >> magic >> w >> h >> max;
  in.get();  // the one whitespace byte before the pixels
  if (magic != "P5" || w <= 0 || h <= 0 || max != 255) return {};
  cv::Mat m(h, w, CV_8U);
  in.read(reinterpret_cast<char*>(m.data), static_cast<std::streamsize>(m.total()));
  return in ? m : cv::Mat();
}

const std::string kMire2 = std::string(RHECS_VISP_IMAGES) + "/mire-2";

std::vector<cv::Mat> mire2() {
  std::vector<cv::Mat> frames;
  for (int k = 1; k <= 501; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "/image.%04d.pgm", k);
    frames.push_back(readPgm(kMire2 + name));
    if (frames.back().empty()) return {};
  }
  return frames;
}

/// The five dots on frame 1, as a person clicks them (within ~1 px of their centres, read off
/// the image): the large one first.
const std::vector<Eigen::Vector2d> kInitialPx = {{160, 213}, {85, 179}, {215, 167}, {242, 248}, {93, 266}};

/// Each dot tracked by a BlobTracker with the defaults (learned window, rim fit) through all
/// frames; invalid (NaN) where not found.
std::vector<std::vector<Eigen::Vector2d>> trackAll(const std::vector<cv::Mat>& frames, std::vector<std::string>* reasons = nullptr) {
  std::vector<std::vector<Eigen::Vector2d>> tracks(kInitialPx.size());
  for (std::size_t d = 0; d < kInitialPx.size(); ++d) {
    vision::BlobTracker t{vision::BlobTrackerRules{}};
    for (std::size_t k = 0; k < frames.size(); ++k) {
      const vision::TrackResult r = k == 0 ? t.start(frames[0], kInitialPx[d]) : t.track(frames[k]);
      tracks[d].push_back(r.found ? r.blob.centre_px : Eigen::Vector2d::Constant(std::nan("")));
      if (!r.found && reasons) reasons->push_back(r.lost_reason);
    }
  }
  return tracks;
}

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

}  // namespace

#ifdef RHECS_HAVE_VISP
/// Every dot of `frames` tracked from its click as vpDot2 tracks it (initTracking at the same
/// click, grey-level precision 0.8): no loss, every frame within 1 px of vpDot2's centre (a swap
/// moves a track by ≥ 16 px, the nearest other blob), and the median distance ≤ 0.15 px per dot.
void expectTracksOfVpDot2(const std::vector<cv::Mat>& frames, const char* what) {
  std::vector<const std::uint8_t*> bytes;
  for (const cv::Mat& f : frames) bytes.push_back(f.data);
  const VispDot2Sequence dot2(bytes, frames[0].cols, frames[0].rows);
  const auto tracks = trackAll(frames);
  for (std::size_t d = 0; d < kInitialPx.size(); ++d) {
    const auto truth = dot2.track(kInitialPx[d].x(), kInitialPx[d].y(), 0.8);
    std::vector<double> error;
    double worst = 0;
    for (std::size_t k = 0; k < frames.size(); ++k) {
      ASSERT_TRUE(tracks[d][k].allFinite()) << what << ": dot " << d << " lost in frame " << k + 1;
      const double e = (tracks[d][k] - Eigen::Vector2d(truth[k][0], truth[k][1])).norm();
      ASSERT_LT(e, 1.0) << what << ": dot " << d << " frame " << k + 1;
      error.push_back(e), worst = std::max(worst, e);
    }
    const double m = median(error);
    if (std::getenv("RHECS_TEST_VERBOSE")) std::printf("%s, dot %zu: median %.3f px, worst %.3f px from vpDot2\n", what, d, m, worst);
    EXPECT_LE(m, 0.15) << what << ": dot " << d;
  }
}

TEST(RealSequence, FiveDotsOfMire2FollowVpDot2WithoutASwapOrALoss) {
  // Goal (issue 13): no swap or loss over the whole sequence, and a median distance to vpDot2
  // ≤ 0.15 px per dot.
  const std::vector<cv::Mat> frames = mire2();
  ASSERT_EQ(frames.size(), 501u) << "visp-images-data's mire-2 not found in " << kMire2;
  expectTracksOfVpDot2(frames, "mire-2");
}

TEST(RealSequence, DarkDotsOnABrightTargetFollowVpDot2Too) {
  // visp-images-data has no sequence of dark blobs; mire-2's own pixels inverted (255 − g) are
  // one, with the same noise, blur and uneven light: the tracker must find the dots darker than
  // their surround (its window learned below the surround) as vpDot2 does on the same frames.
  std::vector<cv::Mat> frames = mire2();
  ASSERT_EQ(frames.size(), 501u) << "visp-images-data's mire-2 not found in " << kMire2;
  frames.resize(200);
  for (cv::Mat& f : frames) f = 255 - f;
  expectTracksOfVpDot2(frames, "mire-2 inverted");
}
#endif

TEST(RealSequence, ADotBlankedForFiveFramesIsReportedLostAndFoundAgain) {
  // Dot 1 (small) painted over with its surround's grey level in frames 200–204: lost there with
  // a reason, found again in frame 205 by the wider search, and from then on where the track of
  // the untouched sequence is (within 0.05 px: the same pixels give the same centre). The other
  // dots are untouched.
  std::vector<cv::Mat> frames = mire2();
  ASSERT_EQ(frames.size(), 501u) << "visp-images-data's mire-2 not found in " << kMire2;
  const auto clean = trackAll(frames);
  for (int k = 199; k < 204; ++k) {
    const Eigen::Vector2d at = clean[1][static_cast<std::size_t>(k)];
    ASSERT_TRUE(at.allFinite());
    const cv::Point c(static_cast<int>(std::lround(at.x())), static_cast<int>(std::lround(at.y())));
    // The target's dark grey just outside the dot (7 px from its centre at this size).
    cv::Mat ring = frames[static_cast<std::size_t>(k)](cv::Rect(c.x - 9, c.y - 9, 19, 19)).clone();
    std::vector<std::uint8_t> v(ring.begin<std::uint8_t>(), ring.end<std::uint8_t>());
    std::nth_element(v.begin(), v.begin() + 4 * static_cast<long>(v.size()) / 10, v.end());
    cv::circle(frames[static_cast<std::size_t>(k)], c, 7, cv::Scalar(v[4 * v.size() / 10]), cv::FILLED);
  }
  std::vector<std::string> reasons;
  const auto blanked = trackAll(frames, &reasons);
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const bool hidden = k >= 199 && k < 204;
    EXPECT_EQ(blanked[1][k].allFinite(), !hidden) << "frame " << k + 1;
    if (!hidden) {
      EXPECT_LT((blanked[1][k] - clean[1][k]).norm(), 0.05) << "frame " << k + 1;
    }
    for (std::size_t d : {0u, 2u, 3u, 4u}) EXPECT_LT((blanked[d][k] - clean[d][k]).norm(), 1e-9) << "dot " << d;
  }
  ASSERT_EQ(reasons.size(), 5u);
  for (const std::string& r : reasons) {
    EXPECT_FALSE(r.empty());
    if (std::getenv("RHECS_TEST_VERBOSE")) std::printf("lost: %s\n", r.c_str());
  }
}
