// io.stereo_recorder: the two views side by side as PNG files, and the ground truth as CSV, so
// that a person can look at what the cameras see. Nothing a stop leaves is half a file: each
// image is written whole and renamed into place, truth.csv is an OutputFile (whole rows, renamed
// over the last one at the end, and locked: a second run into the same folder is refused).
#include <filesystem>
#include <iomanip>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <vector>

#include "rhecs/domain/types.hpp"
#include "rhecs/engine/output_file.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::io {

class StereoRecorder : public Stage {
 public:
  static StageContract contract() {
    return StageContract("io.stereo_recorder",
                         "Sink: writes every n-th frame's two views side by side as DIR/frame_NNNNNN.png and "
                         "DIR/truth.csv: when the truth is connected, one row per frame and feature (else its header only). "
                         "A second run into the same DIR is refused while this one runs.")
        .input<StereoImages>("images", "the two views")
        .optionalInput<GroundTruth>("truth", "ground truth to log (simulation only)")
        .param("directory", std::string("recording"), "output folder (created if missing)")
        .param("every_n", 1, "write one frame in n").range(1, 1000000)
        .evaluation();
  }
  explicit StereoRecorder(const Config& c)
      : dir_(c.param<std::string>("directory")), every_n_(c.param<std::uint64_t>("every_n")), csv_((dir_ / "truth.csv").string()) {
    csv_.writeLine("frame,time_s,feature,x_m,y_m,z_m,u1_px,v1_px,visible1,u2_px,v2_px,visible2,q1_rad,q2_rad,q3_rad");
  }

  void process(Frame& f) override {
    if (const GroundTruth* t = f.tryIn<GroundTruth>("truth")) writeTruth(f.index(), *t);
    if (f.index() % every_n_ != 0) return;
    const StereoImages& s = f.in<StereoImages>("images");
    const int type = s.view[0].channels == 3 ? CV_8UC3 : CV_8UC1;
    // Header-only wraps: no copy of the pixels until hconcat.
    cv::Mat left(s.view[0].height, s.view[0].width, type, const_cast<std::uint8_t*>(s.view[0].pixels.data()));
    cv::Mat right(s.view[1].height, s.view[1].width, type, const_cast<std::uint8_t*>(s.view[1].pixels.data()));
    cv::Mat both;
    cv::hconcat(left, right, both);
    std::ostringstream name;
    name << "frame_" << std::setw(6) << std::setfill('0') << f.index() << ".png";
    const std::string path = (dir_ / name.str()).string();
    std::vector<std::uint8_t> png;
    if (!cv::imencode(".png", both, png)) throw std::runtime_error("cannot encode '" + path + "' as PNG");
    writeFileAtomically(path, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
    ++written_;
  }
  void close() override { csv_.commit(); }
  Metrics summary() const override { return {{"images_written", static_cast<double>(written_)}}; }

 private:
  void writeTruth(std::uint64_t frame, const GroundTruth& t) {
    for (const FeatureTruth& ft : t.features) {
      std::ostringstream row;
      row << std::setprecision(10) << frame << ',' << t.time_s << ',' << ft.name << ',' << ft.world_m.x() << ','
          << ft.world_m.y() << ',' << ft.world_m.z() << ',' << ft.pixel[0].x() << ',' << ft.pixel[0].y() << ','
          << ft.visible[0] << ',' << ft.pixel[1].x() << ',' << ft.pixel[1].y() << ',' << ft.visible[1] << ','
          << t.joints_rad[0] << ',' << t.joints_rad[1] << ',' << t.joints_rad[2];
      csv_.writeLine(row.str());
    }
  }
  std::filesystem::path dir_;
  std::uint64_t every_n_;
  OutputFile csv_;
  std::uint64_t written_ = 0;
};

RHECS_REGISTER_STAGE(StereoRecorder);
RHECS_PLUGIN(io) {}

}  // namespace rhecs::io
