#pragma once
// Finding a bright (or dark) blob by its intensity, and its sub-pixel centre. Pure functions on
// cv::Mat headers; the vision stages are thin adapters over them.
#include <opencv2/core.hpp>
#include <optional>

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

/// Wraps an rhecs::Image (grey) in a cv::Mat header, no copy.
inline cv::Mat asMat(const Image& im) {
  return cv::Mat(im.height, im.width, im.channels == 3 ? CV_8UC3 : CV_8UC1, const_cast<std::uint8_t*>(im.pixels.data()));
}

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

/// The parameters every blob detector shares: area limits, opening, centre method, tracking window.
inline StageContract& declareBlobParams(StageContract& c) {
  return c.param("min_area_px", 10, "smallest accepted component").range(1, 1000000)
      .param("max_area_px", 5000, "largest accepted component").range(1, 1000000)
      .lessOrEqual("min_area_px", "max_area_px")
      .param("open_radius_px", 0, "morphological opening radius (0: none)").range(0, 10)
      .param("pick", std::string("largest"), "which component within the area limits is the feature: the largest, "
             "or by position in the image (highest: smallest v)")
      .choices({"largest", "highest", "lowest", "leftmost", "rightmost"})
      .param("region_px", std::vector<double>{},
             "u0 v0 u1 v1 of camera 1, then of camera 2: search only within these rectangles; empty: the whole image")
      .param("centre", std::string("moments"),
             "moments: coverage-weighted moments (any shape); rim_fit: an ellipse fitted to the rim (round markers; "
             "unbiased where the marker touches other objects)")
      .choices({"moments", "rim_fit"})
      .param("tracking", true, "after a detection, follow the component under its last position, within a window around it "
             "(by the pick rule if none is there); the full frame when lost")
      .param("window_px", 24, "half-size of the tracking window").range(4, 320);
}

/// The ComponentRules of a stage declared with declareBlobParams.
inline ComponentRules componentRules(const Config& c) {
  ComponentRules r;
  r.min_area_px = c.param<int>("min_area_px");
  r.max_area_px = c.param<int>("max_area_px");
  r.open_radius_px = c.param<int>("open_radius_px");
  r.centre = c.param<std::string>("centre") == "rim_fit" ? CentreMethod::RimFit : CentreMethod::Moments;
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

/// One named feature in both views: in a window around its last position when tracking (the
/// whole image on the first frame and whenever it is lost), found by `find(image, roi, near)`
/// (`near`: the last position when tracking). The
/// shared body of the detector stages declared with declareDetectorPorts and declareBlobParams.
class FeatureTracker {
 public:
  FeatureTracker(const Config& c, std::string stage_type, int channels)
      : name_(c.param<std::string>("feature")), stage_type_(std::move(stage_type)), channels_(channels),
        tracking_(c.param<bool>("tracking")), window_(c.param<int>("window_px")) {
    const auto r = c.param<std::vector<double>>("region_px");
    if (!r.empty() && r.size() != 8)
      throw ConfigError("region_px needs 8 numbers (u0 v0 u1 v1 of camera 1, then of camera 2) or none, got " +
                        std::to_string(r.size()));
    for (std::size_t i = 0; i < 2 && !r.empty(); ++i) {
      const double u0 = r[4 * i], v0 = r[4 * i + 1], u1 = r[4 * i + 2], v1 = r[4 * i + 3];
      if (u1 <= u0 || v1 <= v0)
        throw ConfigError("region_px of camera " + std::to_string(i + 1) + " is empty: needs u0 < u1 and v0 < v1");
      region_[i] = cv::Rect(static_cast<int>(u0), static_cast<int>(v0), static_cast<int>(u1 - u0), static_cast<int>(v1 - v0));
    }
  }

  /// Reads the frame's images, finds the feature in both and writes it to the frame's features.
  template <class Find>
  void detect(Frame& f, Find&& find) {
    const StereoImages& images = f.in<StereoImages>("images");
    for (const Image& im : images.view)
      if (im.channels != channels_)
        throw std::runtime_error(stage_type_ + " needs " + (channels_ == 1 ? "grey images (sim.stereo_camera mode: grey)"
                                                                           : "BGR images (sim.stereo_camera mode: bgr)"));
    PixelFeatures out;
    out.points.push_back(update(images, find));
    f.out("features", std::move(out));
  }

 private:
  template <class Find>
  StereoPoint update(const StereoImages& images, Find&& find) {
    StereoPoint p;
    p.name = name_;
    for (int i = 0; i < 2; ++i) {
      const cv::Mat view = asMat(images.view[i]);
      const cv::Rect searched = region_[i] ? *region_[i] : cv::Rect(0, 0, view.cols, view.rows);
      std::optional<Blob> blob;
      if (tracking_ && last_[i])
        blob = find(view, searched & cv::Rect(static_cast<int>(last_[i]->x()) - window_, static_cast<int>(last_[i]->y()) - window_,
                                              2 * window_ + 1, 2 * window_ + 1), last_[i]);
      if (!blob) blob = find(view, searched, std::nullopt);
      if (blob) p.at[i] = blob->centre_px, p.valid[i] = true, p.quality[i] = blob->area_px, last_[i] = blob->centre_px;
      else last_[i].reset();
    }
    return p;
  }

  std::string name_, stage_type_;
  int channels_;
  bool tracking_;
  int window_;
  std::optional<cv::Rect> region_[2];  // none: the whole image
  std::optional<Eigen::Vector2d> last_[2];
};

}  // namespace rhecs::vision
