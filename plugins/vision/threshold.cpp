// vision.threshold: one named feature found by its a-priori intensity (or Otsu), filtered, as a
// sub-pixel centroid; in tracking mode searched only in a window around the last position.
#include "blob.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::vision {

class Threshold : public Stage {
 public:
  static StageContract contract() {
    return StageContract("vision.threshold",
                         "One named feature per camera: pixels in an intensity window (or above Otsu's threshold), "
                         "opened, the largest component within the area limits; its coverage-weighted centroid.")
        .input<StereoImages>("images", "grey images of both cameras")
        .output<PixelFeatures>("features", "the feature, distorted pixels; invalid in a camera where it was not found")
        .requiredParam<std::string>("feature", "the feature's name (e.g. fingertip, object_marker)")
        .param("intensity_min", 200, "lowest grey level of the marker").range(0, 255)
        .param("intensity_max", 255, "highest grey level of the marker").range(0, 255)
        .param("level", std::string("window"), "window: the a-priori intensity window; otsu: the histogram's threshold")
        .choices({"window", "otsu"})
        .param("min_area_px", 10, "smallest accepted component").range(1, 1000000)
        .param("max_area_px", 5000, "largest accepted component").range(1, 1000000)
        .param("open_radius_px", 0, "morphological opening radius (0: none)").range(0, 10)
        .param("tracking", true, "after a detection, search only a window around it; the full frame when lost")
        .param("window_px", 24, "half-size of the tracking window").range(4, 320);
  }
  explicit Threshold(const Config& c) : name_(c.param<std::string>("feature")), window_(c.param<int>("window_px")),
                                        tracking_(c.param<bool>("tracking")) {
    rules_.intensity_min = c.param<int>("intensity_min");
    rules_.intensity_max = c.param<int>("intensity_max");
    rules_.otsu = c.param<std::string>("level") == "otsu";
    rules_.min_area_px = c.param<int>("min_area_px");
    rules_.max_area_px = c.param<int>("max_area_px");
    rules_.open_radius_px = c.param<int>("open_radius_px");
    if (rules_.intensity_min > rules_.intensity_max)
      throw ConfigError("intensity_min (" + std::to_string(rules_.intensity_min) + ") is above intensity_max (" +
                        std::to_string(rules_.intensity_max) + ")");
  }

  void process(Frame& f) override {
    const StereoImages& images = f.in<StereoImages>("images");
    StereoPoint p;
    p.name = name_;
    for (int i = 0; i < 2; ++i) {
      const Image& im = images.view[i];
      if (im.channels != 1) throw std::runtime_error("vision.threshold needs grey images (sim.stereo_camera mode: grey)");
      const cv::Mat grey = asMat(im);
      const cv::Rect full(0, 0, im.width, im.height);
      std::optional<Blob> blob;
      if (tracking_ && last_[i]) {
        const cv::Point2d c(last_[i]->x(), last_[i]->y());
        blob = findBlob(grey, cv::Rect(static_cast<int>(c.x) - window_, static_cast<int>(c.y) - window_, 2 * window_ + 1, 2 * window_ + 1), rules_);
      }
      if (!blob) blob = findBlob(grey, full, rules_);  // first frame, or lost: the whole image
      if (blob) {
        p.at[i] = blob->centre_px, p.valid[i] = true, p.quality[i] = blob->area_px;
        last_[i] = blob->centre_px;
      } else {
        last_[i].reset();
      }
    }
    PixelFeatures out;
    out.points.push_back(std::move(p));
    f.out("features", std::move(out));
  }

 private:
  std::string name_;
  BlobRules rules_;
  int window_;
  bool tracking_;
  std::optional<Eigen::Vector2d> last_[2];
};

RHECS_REGISTER_STAGE(Threshold);
RHECS_PLUGIN(vision) {}

}  // namespace rhecs::vision
