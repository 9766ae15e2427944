// control.teach_place: teaching the place point (paper §3; domain/README.md §5.6). The object is
// put where the task is to put it (by hand, with real devices; in the simulator by the world's
// object_xy_m), the cameras watch it, and this stage writes the mean of its marker's distorted
// pixels in both views over `frames` frames to a file control.pick_place reads (place_file),
// atomically. It uses what the cameras measured only: no ground truth reaches it.
#include <cmath>
#include <filesystem>

#include "controllers.hpp"
#include "rhecs/domain/taught_place.hpp"
#include "rhecs/engine/output_file.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::control {

class TeachPlace : public Stage {
 public:
  static StageContract contract() {
    return StageContract("control.teach_place",
                         "Teaches a place point: the mean distorted pixels (u1, v1, u2, v2) of a feature seen by both "
                         "cameras over `frames` frames, written to `file` (atomically) for control.pick_place's "
                         "place_file; then ends the run. Fails when the feature is not seen on enough frames in time.")
        .input<PixelFeatures>("features", "the feature at the place point, distorted pixels")
        .input<StereoImages>("images", "the views it is seen in (their size goes in the file)")
        .param("feature", std::string("object_marker"), "the feature shown at the place").featureOn("features")
        .param("frames", 60, "frames the mean is over").range(1, 100000)
        .param("settle_frames", 5, "frames ignored at the start (the cameras settle)").range(0, 100000)
        .requiredParam<std::string>("file", "the taught place file to write")
        .param("timeout_s", 10.0, "not done within this (the feature unseen): the run fails").range(0.1, 1e5).unit("s");
  }
  explicit TeachPlace(const Config& c)
      : feature_(c.param<std::string>("feature")), frames_(c.param<int>("frames")),
        settle_(c.param<int>("settle_frames")), file_(c.param<std::string>("file")),
        timeout_s_(c.param<double>("timeout_s")) {}

  void process(Frame& f) override {
    if (written_) return;
    const StereoImages& images = f.in<StereoImages>("images");
    const auto px = seenByBoth(f.in<PixelFeatures>("features"), feature_);
    if (f.index() >= static_cast<std::uint64_t>(settle_) && px) {
      sum_ += *px, sum_sq_ += px->cwiseProduct(*px), ++seen_;
      width_px_ = images.view[0].width, height_px_ = images.view[0].height;
    }
    if (seen_ >= frames_) return write(f);
    if (f.time_s() > timeout_s_)
      f.failTask(formatted("the %s feature was seen by both cameras on %d of the %d frames needed within %.2f s",
                           feature_.c_str(), seen_, frames_, timeout_s_));
  }

  void close() override {
    if (!written_)
      throw TaskFailure(formatted("the run ended with the %s feature seen by both cameras on %d of the %d frames needed",
                                  feature_.c_str(), seen_, frames_));
  }

  Metrics summary() const override {
    Metrics m{{"frames_seen", static_cast<double>(seen_)}, {"taught", written_ ? 1.0 : 0.0}};
    if (written_) m.emplace_back("spread_px", taught_.spread_px.maxCoeff());
    return m;
  }

 private:
  void write(Frame& f) {
    taught_.feature = feature_, taught_.frames = seen_;
    taught_.pixel_px = sum_ / seen_;
    taught_.spread_px = (sum_sq_ / seen_ - taught_.pixel_px.cwiseProduct(taught_.pixel_px)).cwiseMax(0.0).cwiseSqrt();
    taught_.image_width_px = width_px_, taught_.image_height_px = height_px_;
    if (const auto folder = std::filesystem::path(file_).parent_path(); !folder.empty())
      std::filesystem::create_directories(folder);  // throws, naming it, when it cannot
    writeFileAtomically(file_, taughtPlaceToYaml(taught_));
    written_ = true;
    const Eigen::Vector4d& p = taught_.pixel_px;
    f.log().info(formatted("taught the place: %s at (%.3f, %.3f) (%.3f, %.3f) px, spread %.3f px over %d frames, to %s",
                           feature_.c_str(), p[0], p[1], p[2], p[3], taught_.spread_px.maxCoeff(), seen_, file_.c_str()));
    f.endOfStream();
  }

  std::string feature_;
  int frames_, settle_;
  std::string file_;
  double timeout_s_;
  Eigen::Vector4d sum_ = Eigen::Vector4d::Zero(), sum_sq_ = Eigen::Vector4d::Zero();
  int seen_ = 0, width_px_ = 0, height_px_ = 0;
  bool written_ = false;
  TaughtPlace taught_;
};

RHECS_REGISTER_STAGE(TeachPlace);

}  // namespace rhecs::control
