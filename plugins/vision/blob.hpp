#pragma once
// Finding a bright (or dark) blob by its intensity, and its sub-pixel centre. Pure functions on
// cv::Mat headers; the vision stages are thin adapters over them.
#include <opencv2/core.hpp>
#include <functional>
#include <optional>

#include "image_mat.hpp"  // asMat: the functions here take an Image as a cv::Mat
#include "rhecs/domain/types.hpp"
#include "rhecs/engine/config.hpp"
#include "rhecs/engine/contract.hpp"
#include "rhecs/engine/stage.hpp"

namespace rhecs::vision {

/// How the sub-pixel centre of the chosen component is measured.
enum class CentreMethod {
  Moments,  ///< coverage-weighted moments: any shape
  RimFit,   ///< an ellipse fitted to the rim (rim_fit.hpp): round markers, robust to what touches them;
            ///< the moments where too little of the rim is clean to fit
  Region,   ///< the centroid of the component with its holes filled (what vpDot2 computes): any
            ///< marker whose rim is symmetric, however unevenly lit its interior
};

/// Which of the components within the area limits is the feature: a position rule, for scenes
/// with several blobs of the marker's intensity (the highest in the image, the leftmost, ...).
enum class Pick { Largest, Highest, Lowest, Leftmost, Rightmost };

/// What every detector does once it has a mask: which component, and how its centre is measured.
struct ComponentRules {
  int min_area_px = 10, max_area_px = 5000;
  int open_radius_px = 0;  ///< morphological opening, 0: none
  Pick pick = Pick::Largest;
  CentreMethod centre = CentreMethod::Moments;
};

/// Whether a component of `area_px` and centroid `at` is a better pick than one of `other_area_px`
/// at `other` (image v grows downwards: the highest has the smallest v).
inline bool betterPick(Pick pick, int area_px, const Eigen::Vector2d& at, int other_area_px, const Eigen::Vector2d& other) {
  switch (pick) {
    case Pick::Highest: return at.y() < other.y();
    case Pick::Lowest: return at.y() > other.y();
    case Pick::Leftmost: return at.x() < other.x();
    case Pick::Rightmost: return at.x() > other.x();
    case Pick::Largest: break;
  }
  return area_px > other_area_px;
}

struct BlobRules {
  int intensity_min = 200, intensity_max = 255;  ///< the a-priori intensity window of the marker
  bool otsu = false;                             ///< threshold from the histogram instead (lower bound)
  ComponentRules component;
};

struct Blob {
  Eigen::Vector2d centre_px;  ///< by the CentreMethod (coverage moments or rim fit), pixel centres at integers
  double area_px = 0;
  cv::Rect box;
};

/// HSV ranges of a coloured marker (OpenCV's scales: hue 0–180, saturation and value 0–255).
/// A hue range with min > max wraps through 180 → 0 (reds).
struct ColourRules {
  int hue_min = 0, hue_max = 10, saturation_min = 100, saturation_max = 255, value_min = 80, value_max = 255;
  ComponentRules component;
};

/// The blob of BGR pixels within the HSV ranges that the rules pick; its centre as for findBlob, with the
/// coverage of each edge pixel read off the colour (a mix of marker and background colours).
std::optional<Blob> findColourBlob(const cv::Mat& bgr, const cv::Rect& roi, const ColourRules& rules,
                                   const std::optional<Eigen::Vector2d>& near = std::nullopt);

/// The blob within `roi` whose pixels lie in the intensity window, whose area obeys the rules,
/// that the rules pick (the largest, or by position); its centre by the rules' CentreMethod.
/// Components are seeded on a grid whose step comes from min_area_px (a roughly round component
/// of that area always holds a grid point; a thin one may be missed) and flood-filled, so that
/// the cost follows the grid, not the image.
/// With an opening, OpenCV's morphology and connected components do the work instead.
/// `near` (tracking: where the feature was last seen): the component under that pixel, if there
/// is one within the area limits, is the feature, whatever the pick rule says; so a tracker
/// follows what it found and need not search its window.
std::optional<Blob> findBlob(const cv::Mat& grey, const cv::Rect& roi, const BlobRules& rules,
                             const std::optional<Eigen::Vector2d>& near = std::nullopt);

struct FilledComponent;
class RowSpans;
/// The centre, by `method`, of a filled component `c` (component_fill.hpp) whose pixels are
/// `own`, reading the grey levels of `grey` as findBlob does; `raw_levels`: it was segmented on
/// the raw grey levels, so that its median level is theirs.
std::optional<Blob> measureFilled(const cv::Mat& grey, const FilledComponent& c, const RowSpans& own, CentreMethod method,
                                  bool raw_levels);

/// The parameters every blob detector shares: area limits, opening, centre method, tracking window,
/// where to start, and the shape a tracked blob must keep.
inline StageContract& declareBlobParams(StageContract& c) {
  return c.param("min_area_px", 10, "smallest accepted component").range(1, 1000000).unit("px")
      .param("max_area_px", 5000, "largest accepted component").range(1, 1000000).unit("px")
      .lessOrEqual("min_area_px", "max_area_px")
      .param("open_radius_px", 0, "morphological opening radius (0: none)").range(0, 10).unit("px")
      .param("pick", std::string("largest"), "which component within the area limits is the feature when it is first "
             "found without initial_px: the largest, or by position in the image (highest: smallest v)")
      .choices({"largest", "highest", "lowest", "leftmost", "rightmost"})
      .param("region_px", std::vector<double>{},
             "u0 v0 u1 v1 of camera 1, then of camera 2: search only within these rectangles; empty: the whole image")
      .param("initial_px", std::vector<double>{},
             "u1 v1 u2 v2: start at the blob under (or next to) these pixels in each camera, as vpDot2's initTracking at a "
             "clicked point; empty: start at the component `pick` chooses")
      .param("centre", std::string("region"),
             "region: centroid of the component, holes filled (vpDot2's; any marker with a symmetric rim, however unevenly "
             "lit inside); moments: coverage-weighted moments (uniform markers: reads sub-pixel coverage off the grey "
             "levels); rim_fit: an ellipse fitted to the rim (round markers that other objects touch, e.g. the fingertip)")
      .choices({"region", "moments", "rim_fit"})
      .param("tracking", true, "after a detection, follow it: the component nearest the position predicted from the last "
             "two frames that passes the shape test (never simply the largest); lost: searched around its predicted "
             "position for 10 frames, then the whole image")
      .param("window_px", 24, "half-size of the tracking window beyond the blob's radius (≥ its motion per frame)").range(4, 320).unit("px")
      .param("area_ratio", 2.0, "tracking: a component's area must lie within [last / ratio, last · ratio] of the last "
             "accepted one").range(1.05, 100)
      .param("min_fill", 0.6, "tracking: smallest fill of the ellipse of its second moments (a filled ellipse: 1; a ring "
             "or a ragged patch: less)").range(0, 1)
      .param("min_contrast", 20.0, "tracking: smallest difference between the median grey levels of the component and of "
             "the ring 3–6 px around it").range(0, 255).unit("grey levels");
}

/// The ComponentRules of a stage declared with declareBlobParams.
inline ComponentRules componentRules(const Config& c) {
  ComponentRules r;
  r.min_area_px = c.param<int>("min_area_px");
  r.max_area_px = c.param<int>("max_area_px");
  r.open_radius_px = c.param<int>("open_radius_px");
  const std::string centre = c.param<std::string>("centre");
  r.centre = centre == "rim_fit" ? CentreMethod::RimFit : centre == "moments" ? CentreMethod::Moments : CentreMethod::Region;
  const std::string pick = c.param<std::string>("pick");
  r.pick = pick == "highest" ? Pick::Highest : pick == "lowest" ? Pick::Lowest : pick == "leftmost" ? Pick::Leftmost
           : pick == "rightmost" ? Pick::Rightmost : Pick::Largest;
  return r;  // min_area_px ≤ max_area_px: a rule of the contract, checked by validation
}

/// The ports and the feature's name, which every blob detector has. `channels`: 1 grey, 3 BGR.
inline StageContract& declareDetectorPorts(StageContract& c, int channels) {
  return c.input<StereoImages>("images", channels == 1 ? "grey images of both cameras" : "BGR images of both cameras")
      .output<PixelFeatures>("features", "the feature, distorted pixels; invalid in a camera where it was not found")
      .namedBy("feature")
      .requiredParam<std::string>("feature", "the feature's name (e.g. fingertip, object_marker)");
}

}  // namespace rhecs::vision
