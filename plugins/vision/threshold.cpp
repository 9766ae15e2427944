// vision.threshold: one named feature found by its intensity, as a sub-pixel centre; started at
// initial_px or at the component the pick rule chooses, then tracked (feature_tracker.hpp).
#include "feature_tracker.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::vision {

class Threshold : public Stage {
 public:
  static StageContract contract() {
    StageContract c = StageContract("vision.threshold",
                         "One named feature per camera: a bright (or dark) blob, started at initial_px or at the component "
                         "within the area limits that `pick` chooses, then tracked: the component nearest the predicted "
                         "position that passes the shape test (area, fill, contrast), in an intensity window learned from "
                         "the blob's own grey levels (or hand-set, or Otsu's); lost blobs are reported (with the reason) "
                         "and searched for again.");
    declareDetectorPorts(c, 1)
        .param("intensity_min", 200, "lowest grey level of the marker (level: window; and where the first detection "
               "is made without initial_px)").range(0, 255)
        .param("intensity_max", 255, "highest grey level of the marker").range(0, 255)
        .lessOrEqual("intensity_min", "intensity_max")
        .param("level", std::string("learned"),
               "learned: from the blob's own grey levels and its surround's, at threshold_fraction between them, "
               "re-learned on every detection (illumination drift); window: intensity_min … intensity_max throughout (learned where at the start 3 σ of the pixel noise "
               "reaches past the window's edge from the blob's level: a ragged component otherwise); "
               "otsu: Otsu's threshold of the search window each frame")
        .choices({"learned", "window", "otsu"})
        .param("threshold_fraction", 0.5, "level: learned — where the threshold lies from the surround's median (0) to "
               "the blob's (1); 0.5: where a blurred rim is half covered").range(0.05, 0.95)
        .param("smooth_radius_px", 2, "tracking, where the pixel noise σ (measured around the blob) comes within 3 σ of "
               "the learned threshold from the blob's or the surround's level: segment a (2r+1)² box mean of the image "
               "instead (noise σ / (2r+1)), r as small as suffices and at most this; the centre still reads the raw "
               "pixels. 0: the raw pixels always").range(0, 5).unit("px");
    return declareBlobParams(c);
  }
  explicit Threshold(const Config& c) : tracker_(c, "vision.threshold", 1, trackerRules(c), [this] { return window(); }) {
    rules_.intensity_min = c.param<int>("intensity_min");
    rules_.intensity_max = c.param<int>("intensity_max");
    // The first detection without initial_px: Otsu's of the whole image, or the hand-set window.
    rules_.otsu = c.param<std::string>("level") == "otsu";
    rules_.component = componentRules(c);
  }

  void process(Frame& f) override {
    tracker_.detect(f, [&](const cv::Mat& grey, const cv::Rect& roi, const std::optional<Eigen::Vector2d>& near) {
      return findBlob(grey, roi, rules_, near);
    });
  }

 private:
  static BlobTrackerRules trackerRules(const Config& c) {
    BlobTrackerRules r = blobTrackerRules(c);
    const std::string level = c.param<std::string>("level");
    r.level = level == "window" ? Level::Window : level == "otsu" ? Level::Otsu : Level::Learned;
    r.intensity_min = c.param<int>("intensity_min"), r.intensity_max = c.param<int>("intensity_max");
    r.threshold_fraction = c.param<double>("threshold_fraction");
    r.smooth_radius_px = c.param<int>("smooth_radius_px");
    return r;
  }
  std::pair<int, int> window() const { return {rules_.intensity_min, rules_.intensity_max}; }

  BlobRules rules_;
  FeatureTracker tracker_;
};

RHECS_REGISTER_STAGE(Threshold);
RHECS_PLUGIN(vision) {}

}  // namespace rhecs::vision
