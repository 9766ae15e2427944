// io.stereo_recorder: what a camera run needs to be replayed (io.playback): both views as
// lossless PNG, each frame's time stamps, and the truth and joint readings where the source has
// them (format: recording_format.hpp). Nothing a stop leaves is half a file: each image is
// written whole and renamed into place, the CSVs are OutputFiles (whole rows, renamed over the
// last ones at the end, and locked: a second run into the same folder is refused).

#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <vector>

#include "image_mat.hpp"
#include "recording_format.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/engine/output_file.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::io {

namespace rec = recording;

class StereoRecorder : public Stage {
 public:
  static StageContract contract() {
    return StageContract("io.stereo_recorder",
                         "Sink: records a camera run for io.playback. Every n-th frame: DIR/left/NNNNNN.png and "
                         "DIR/right/NNNNNN.png (the two views, lossless PNG, NNNNNN the frame number) and a row of "
                         "DIR/frames.csv (frame,time_s,stamp1_s,stamp2_s,left,right: the frame time, the views' capture "
                         "stamps, the image files), written once both images are in place. Every frame: DIR/truth.csv "
                         "(frame,time_s,feature,x_m,y_m,z_m,u1_px,v1_px,visible1,u2_px,v2_px,visible2,q1_rad,q2_rad,q3_rad; "
                         "a row per feature) when `truth` is connected, and DIR/joints.csv "
                         "(frame,time_s,q1_rad,q2_rad,q3_rad,dq1_rad_s,dq2_rad_s,dq3_rad_s,grasping) when `joints` is; "
                         "else their header only. Numbers are the shortest decimals that read back bit-identical. The CSVs "
                         "appear when the run ends (until then: NAME.partial); a second run into the same DIR is refused. "
                         "One camera (`image` instead of `images`): DIR/left/ only, and stamp2_s and right empty.")
        .optionalInput<StereoImages>("images", "the two views")
        .optionalInput<Image>("image", "one camera's view (instead of `images`)")
        .optionalInput<GroundTruth>("truth", "ground truth to record (simulation only)")
        .optionalInput<JointState>("joints", "joint readings to record")
        .param("directory", std::string("recording"), "output folder (created if missing)")
        .param("every_n", 1, "record the images of one frame in n (truth and joints: every frame)").range(1, 1000000)
        .evaluation();
  }
  explicit StereoRecorder(const Config& c)
      : dir_(c.param<std::string>("directory")), every_n_(c.param<std::uint64_t>("every_n")),
        frames_((dir_ / rec::kFramesFile).string()), truth_((dir_ / rec::kTruthFile).string()),
        joints_((dir_ / rec::kJointsFile).string()) {
    frames_.writeLine(rec::kFramesHeader);
    truth_.writeLine(rec::kTruthHeader);
    joints_.writeLine(rec::kJointsHeader);
    for (std::string_view view : rec::kViewFolder) std::filesystem::create_directories(dir_ / view);
  }

  void process(Frame& f) override {
    if (const GroundTruth* t = f.tryIn<GroundTruth>("truth")) writeTruth(f.index(), *t);
    if (const JointState* q = f.tryIn<JointState>("joints")) writeJoints(f, *q);
    if (f.index() % every_n_ != 0) return;
    const std::string row = std::to_string(f.index()) + ',' + rec::number(f.time_s()) + ',';
    if (const Image* one = f.tryIn<Image>("image")) {
      frames_.writeLine(row + rec::number(one->stamp_s) + ",," + writeView(*one, 0, f.index()) + ',');
      ++written_;
      return;
    }
    const StereoImages* s = f.tryIn<StereoImages>("images");
    if (!s) return;  // no images this frame
    std::string files[2];
    // PNG encoding is most of the work (~3 ms a 640×480 view): the two views on two cores.
    forBothViews([&](int i) { files[i] = writeView(s->view[i], i, f.index()); });
    frames_.writeLine(row + rec::number(s->view[0].stamp_s) + ',' + rec::number(s->view[1].stamp_s) + ',' + files[0] + ',' + files[1]);
    ++written_;
  }
  void close() override {
    frames_.commit();
    truth_.commit();
    joints_.commit();
  }
  Metrics summary() const override { return {{"frames_written", static_cast<double>(written_)}}; }

 private:
  /// Writes the view whole (a temporary file renamed into place); returns its name in the folder.
  std::string writeView(const Image& im, int view, std::uint64_t frame) const {
    if (im.channels != 1 && im.channels != 3)
      throw std::runtime_error("view " + std::to_string(view + 1) + " has " + std::to_string(im.channels) +
                               " channels; the recording takes 1 (grey) or 3 (BGR)");
    const cv::Mat m = asMat(im);  // a header-only wrap: no copy of the pixels
    const std::string name = rec::viewFile(view, frame), path = (dir_ / name).string();
    std::vector<std::uint8_t> png;
    // OpenCV's default PNG settings (zlib level 1, RLE strategy): the fastest and smallest of the
    // settings measured (README.md, "Recording and playback").
    if (!cv::imencode(".png", m, png)) throw std::runtime_error("cannot encode '" + path + "' as PNG");
    writeFileAtomically(path, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
    return name;
  }

  void writeTruth(std::uint64_t frame, const GroundTruth& t) {
    for (const FeatureTruth& ft : t.features) {
      if (ft.name.find_first_of(",\n\r") != std::string::npos)
        throw std::runtime_error("the feature name '" + ft.name + "' holds a comma or a line break: truth.csv cannot hold it");
      std::ostringstream row;
      row << frame << ',' << rec::number(t.time_s) << ',' << ft.name;
      for (int k = 0; k < 3; ++k) row << ',' << rec::number(ft.world_m[k]);
      for (int i = 0; i < 2; ++i)
        row << ',' << rec::number(ft.pixel[i].x()) << ',' << rec::number(ft.pixel[i].y()) << ',' << ft.visible[i];
      for (int k = 0; k < 3; ++k) row << ',' << rec::number(t.joints_rad[k]);
      truth_.writeLine(row.str());
    }
  }
  void writeJoints(const Frame& f, const JointState& q) {
    std::ostringstream row;
    row << f.index() << ',' << rec::number(f.time_s());
    for (int k = 0; k < 3; ++k) row << ',' << rec::number(q.position_rad[k]);
    for (int k = 0; k < 3; ++k) row << ',' << rec::number(q.velocity_rad_s[k]);
    row << ',' << q.grasping;
    joints_.writeLine(row.str());
  }

  std::filesystem::path dir_;
  std::uint64_t every_n_;
  OutputFile frames_, truth_, joints_;
  std::uint64_t written_ = 0;
};

RHECS_REGISTER_STAGE(StereoRecorder);
RHECS_PLUGIN(io) {}

}  // namespace rhecs::io
