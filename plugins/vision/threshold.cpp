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
                         "opened, the largest component within the area limits; its coverage-weighted centroid.")
        .input<StereoImages>("images", "grey images of both cameras")
        .output<PixelFeatures>("features", "the feature, distorted pixels; invalid in a camera where it was not found")
        .requiredParam<std::string>("feature", "the feature's name (e.g. fingertip, object_marker)")
        .param("intensity_min", 200, "lowest grey level of the marker").range(0, 255)
        .param("intensity_max", 255, "highest grey level of the marker").range(0, 255)
        .param("level", std::string("window"), "window: the a-priori intensity window; otsu: the histogram's threshold")
        .choices({"window", "otsu"});
    return declareBlobParams(c);
  }
  explicit Threshold(const Config& c)
      : tracker_(c.param<std::string>("feature"), c.param<bool>("tracking"), c.param<int>("window_px")) {
    rules_.intensity_min = c.param<int>("intensity_min");
    rules_.intensity_max = c.param<int>("intensity_max");
    rules_.otsu = c.param<std::string>("level") == "otsu";
    rules_.component = componentRules(c);
    if (rules_.intensity_min > rules_.intensity_max)
      throw ConfigError("intensity_min (" + std::to_string(rules_.intensity_min) + ") is above intensity_max (" +
                        std::to_string(rules_.intensity_max) + ")");
  }

  void process(Frame& f) override {
    const StereoImages& images = f.in<StereoImages>("images");
    for (const Image& im : images.view)
      if (im.channels != 1) throw std::runtime_error("vision.threshold needs grey images (sim.stereo_camera mode: grey)");
    PixelFeatures out;
    out.points.push_back(tracker_.update(images, [&](const cv::Mat& grey, const cv::Rect& roi) { return findBlob(grey, roi, rules_); }));
    f.out("features", std::move(out));
  }

 private:
  FeatureTracker tracker_;
  BlobRules rules_;
};

RHECS_REGISTER_STAGE(Threshold);
RHECS_PLUGIN(vision) {}

}  // namespace rhecs::vision
