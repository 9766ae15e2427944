// vision.colour_segment: one named feature found by its colour (HSV ranges), the alternative to
// intensity thresholding; the same outputs and tracking.
#include "feature_tracker.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::vision {

class ColourSegment : public Stage {
 public:
  static StageContract contract() {
    StageContract c = StageContract("vision.colour_segment",
                         "One named feature per camera: BGR pixels within HSV ranges, opened, the component within "
                         "the area limits that `pick` chooses; its centre by moments or rim fit (coverage read off the colour).");
    declareDetectorPorts(c, 3)
        .param("hue_min", 0, "lowest hue (OpenCV: 0–180); above hue_max the range wraps through red").range(0, 180)
        .param("hue_max", 10, "highest hue").range(0, 180)
        .param("saturation_min", 100, "lowest saturation").range(0, 255)
        .param("saturation_max", 255, "highest saturation").range(0, 255)
        .param("value_min", 80, "lowest value (brightness)").range(0, 255)
        .param("value_max", 255, "highest value").range(0, 255)
        .lessOrEqual("saturation_min", "saturation_max")
        .lessOrEqual("value_min", "value_max");  // hue alone may wrap: hue_min > hue_max runs through red
    return declareBlobParams(c);
  }
  explicit ColourSegment(const Config& c)
      : tracker_(c, "vision.colour_segment", 3) {
    rules_.hue_min = c.param<int>("hue_min"), rules_.hue_max = c.param<int>("hue_max");
    rules_.saturation_min = c.param<int>("saturation_min"), rules_.saturation_max = c.param<int>("saturation_max");
    rules_.value_min = c.param<int>("value_min"), rules_.value_max = c.param<int>("value_max");
    rules_.component = componentRules(c);
  }

  void process(Frame& f) override {
    tracker_.detect(f, [&](const cv::Mat& bgr, const cv::Rect& roi, const std::optional<Eigen::Vector2d>& near) {
      return findColourBlob(bgr, roi, rules_, near);
    });
  }

 private:
  FeatureTracker tracker_;
  ColourRules rules_;
};

RHECS_REGISTER_STAGE(ColourSegment);

}  // namespace rhecs::vision
