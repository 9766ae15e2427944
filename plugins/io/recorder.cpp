// io.recorder: one CSV row per frame of what a control pipeline did (phase, image error, joints,
// command, and the truth when simulated), and optionally a video of the two views with the
// features and the state drawn on them.
#include <cmath>
#include <filesystem>
#include <sstream>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "image_mat.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::io {

class Recorder : public Stage {
 public:
  static StageContract contract() {
    return StageContract("io.recorder",
                         "Sink: per frame, a CSV row of the task's phase and image error, the measured joints, the command, "
                         "and (simulation) the true joints and the true distance of the fingertip from the task's target; "
                         "optionally an MJPG video of both views with the features, phase and error drawn.")
        .input<JointState>("joints", "measured joint readings")
        .optionalInput<Target>("target", "the task's target (phase, goal)")
        .optionalInput<ControlStatus>("status", "the controller's status (image error)")
        .optionalInput<JointCommand>("command", "the command sent to the hand")
        .optionalInput<GroundTruth>("truth", "ground truth (simulation only)")
        .optionalInput<PixelFeatures>("features", "features to draw on the video")
        .optionalInput<StereoImages>("images", "the views, for the video")
        .param("csv", std::string("recording/control.csv"), "the CSV file")
        .param("video", std::string(), "an .avi file (MJPG) of the two views, annotated; empty: none")
        .param("video_every_n", 1, "put one frame in n into the video").range(1, 1000)
        .param("tip_feature", std::string("fingertip"), "the fingertip's feature name, for the true error")
        .evaluation();
  }
  explicit Recorder(const Config& c)
      : csv_(c.param<std::string>("csv")), video_path_(c.param<std::string>("video")),
        every_n_(c.param<std::uint64_t>("video_every_n")), tip_(c.param<std::string>("tip_feature")),
        fps_(c.run().rate_hz / static_cast<double>(every_n_)) {
    csv_.writeLine("frame,time_s,phase,error_px,q1_rad,q2_rad,q3_rad,grasping,command_mode,command1,command2,command3,grip,"
                   "true_q1_rad,true_q2_rad,true_q3_rad,true_tip_to_target_mm");
  }

  void process(Frame& f) override {
    const JointState& q = f.in<JointState>("joints");
    const Target* target = f.tryIn<Target>("target");
    const ControlStatus* status = f.tryIn<ControlStatus>("status");
    const JointCommand* cmd = f.tryIn<JointCommand>("command");
    const GroundTruth* truth = f.tryIn<GroundTruth>("truth");
    std::ostringstream row;
    row << f.index() << ',' << f.time_s() << ',' << (target ? toString(target->phase) : "") << ','
         << (status ? status->error_px : NAN);
    for (int j = 0; j < 3; ++j) row << ',' << q.position_rad[j];
    row << ',' << q.grasping << ',' << (cmd ? (cmd->mode == JointCommandMode::Position ? "position" : "velocity") : "");
    for (int j = 0; j < 3; ++j) row << ',' << (cmd ? cmd->value[j] : NAN);
    row << ',' << (!cmd ? "" : cmd->grip == GripAction::Grasp ? "grasp" : cmd->grip == GripAction::Release ? "release" : "none");
    for (int j = 0; j < 3; ++j) row << ',' << (truth ? truth->joints_rad[j] : NAN);
    double error_mm = NAN;
    if (truth && target)
      if (const auto goal = trueTarget(*truth, *target); goal)
        if (const FeatureTruth* tip = truth->find(tip_)) error_mm = (tip->world_m - *goal).norm() * 1e3;
    row << ',' << error_mm;
    csv_.writeLine(row.str());
    if (!video_path_.empty() && f.index() % every_n_ == 0)
      if (const StereoImages* images = f.tryIn<StereoImages>("images")) writeVideo(f, *images, f.tryIn<PixelFeatures>("features"), target, status);
  }

  void close() override {
    csv_.commit();
    if (video_.isOpened()) {
      video_.release();
      std::filesystem::rename(partialVideo(), video_path_);  // the whole video, or the one before it
    }
  }

 private:
  void writeVideo(const Frame& f, const StereoImages& s, const PixelFeatures* features, const Target* target,
                  const ControlStatus* status) {
    cv::Mat both(s.view[0].height, s.view[0].width * 2, CV_8UC3);
    for (int i = 0; i < 2; ++i) {
      const Image& im = s.view[i];
      const cv::Mat view = asMat(im);
      cv::Mat out = both(cv::Rect(i * im.width, 0, im.width, im.height));
      if (im.channels == 3) view.copyTo(out);
      else cv::cvtColor(view, out, cv::COLOR_GRAY2BGR);
      if (features)
        for (const StereoPoint& p : features->points)
          if (p.valid[i]) {
            const cv::Point at(static_cast<int>(std::lround(p.at[i].x())), static_cast<int>(std::lround(p.at[i].y())));
            cv::circle(out, at, 9, {0, 200, 255}, 1, cv::LINE_AA);
            cv::putText(out, p.name, at + cv::Point(11, -6), cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 200, 255}, 1, cv::LINE_AA);
          }
    }
    const std::string text = formatted("frame %llu  %s  image error %.3f px", static_cast<unsigned long long>(f.index()),
                                       target ? std::string(toString(target->phase)).c_str() : "", status ? status->error_px : NAN);
    cv::putText(both, text, {10, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.6, {255, 255, 255}, 1, cv::LINE_AA);
    if (!video_.isOpened() && !video_.open(partialVideo(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps_, both.size()))
      throw std::runtime_error("cannot write the video '" + video_path_ + "' (MJPG .avi)");
    video_.write(both);
  }

  /// Where the video is written until close(): x.avi → x.partial.avi (OpenCV reads the container from the extension).
  std::string partialVideo() const {
    const std::filesystem::path p(video_path_);
    return (p.parent_path() / (p.stem().string() + ".partial" + p.extension().string())).string();
  }

  OutputFile csv_;
  std::string video_path_;
  std::uint64_t every_n_;
  std::string tip_;
  double fps_;
  cv::VideoWriter video_;
};

RHECS_REGISTER_STAGE(Recorder);

}  // namespace rhecs::io
