// vision.threshold: one named feature found by its a-priori intensity (or Otsu), filtered, as a
// sub-pixel centroid; in tracking mode searched only in a window around the last position.
#include "blob.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::vision {

class Threshold : public Stage {
 public:
  static StageContract contract() {
    StageContract c = StageContract("vision.threshold",
                         "One named feature per camera: pixels in an intensity window (or above Otsu's threshold), "
                         "opened, the component within the area limits that `pick` chooses (largest, or by position); its centre by moments or rim fit.");
    declareDetectorPorts(c, 1)
        .param("intensity_min", 200, "lowest grey level of the marker").range(0, 255)
        .param("intensity_max", 255, "highest grey level of the marker").range(0, 255)
        .lessOrEqual("intensity_min", "intensity_max")
        .param("level", std::string("window"), "window: the a-priori intensity window; otsu: the histogram's threshold")
        .choices({"window", "otsu"});
    return declareBlobParams(c);
  }
  explicit Threshold(const Config& c)
      : tracker_(c, "vision.threshold", 1) {
    rules_.intensity_min = c.param<int>("intensity_min");
    rules_.intensity_max = c.param<int>("intensity_max");
    rules_.otsu = c.param<std::string>("level") == "otsu";
    rules_.component = componentRules(c);
  }

  void process(Frame& f) override {
    tracker_.detect(f, [&](const cv::Mat& grey, const cv::Rect& roi, const std::optional<Eigen::Vector2d>& near) {
      return findBlob(grey, roi, rules_, near);
    });
  }

 private:
  FeatureTracker tracker_;
  BlobRules rules_;
};

RHECS_REGISTER_STAGE(Threshold);
RHECS_PLUGIN(vision) {}

}  // namespace rhecs::vision
