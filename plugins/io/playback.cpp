// io.playback: a source that replays an io.stereo_recorder recording (recording_format.hpp), so
// that perception can be run again, and compared, on exactly what the cameras saw.
//
// Simulated clock: every recorded frame in order, one per engine frame, deterministic.
// Realtime clock: on each tick the newest recorded frame that is due (its stamp's offset from
// the first frame's ≤ the wall time since the first tick), like a live camera: a replay that
// falls behind skips frames (counted) rather than queue them.
// Everything that can be checked before the first frame is: the folder, the CSVs (strict: a bad
// row fails the run at start, naming file:line), and that every image file is there.

#include <chrono>
#include <thread>
#include <filesystem>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "image_mat.hpp"
#include "recording_format.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"
#include "rhecs/text_file.hpp"

namespace rhecs::io {

namespace rec = recording;
namespace fs = std::filesystem;

namespace {

/// A recording's PNG is far below this; a larger file given by mistake fails at once.
constexpr std::size_t kMaxImageBytes = 256u << 20;
/// Not the configuration files' 16 MB: truth.csv grows ~50 kB a second at 60 Hz with four
/// features (16 MB would be 5 minutes); this is hours of it.
constexpr std::size_t kMaxCsvBytes = std::size_t{1} << 30;

struct RecordedFrame {
  std::uint64_t frame = 0;
  double time_s = 0;
  double stamp_s[2] = {0, 0};
  std::string file[2];  ///< relative to the recording's folder; file[1] empty: one camera
  bool mono() const { return file[1].empty(); }
};

/// Calls row(fields, line) for each row of the CSV at path after its header; throws
/// std::runtime_error naming path:line and what would be valid. `optional`: a missing file
/// has no rows (false is returned).
template <class Row>
bool readCsv(const fs::path& path, std::string_view header, bool optional, Row row) {
  const TextFile file = readTextFile(path.string(), kMaxCsvBytes);
  if (!file.ok()) {
    if (optional && !fs::exists(path)) return false;
    std::string why = file.error;
    if (fs::exists(path.string() + ".partial"))
      why += "; '" + path.string() + ".partial' is there: the recording run did not end cleanly (its rows are whole: "
             "renamed to " + path.filename().string() + " it can be replayed)";
    throw std::runtime_error("cannot read '" + path.string() + "': " + why);
  }
  const std::string_view text = file.text;
  const std::size_t columns = rec::splitRow(header).size();
  std::size_t start = 0;
  for (std::size_t line = 1; start < text.size(); ++line) {
    const std::size_t end = text.find('\n', start);
    const std::string where = path.string() + ":" + std::to_string(line) + ": ";
    if (end == std::string_view::npos) throw std::runtime_error(where + "the row is cut short (no line end): the file is truncated");
    const std::string_view l = text.substr(start, end - start);
    start = end + 1;
    if (line == 1) {
      if (l != header) throw std::runtime_error(where + "the header is '" + std::string(l) + "'; expected '" + std::string(header) + "'");
      continue;
    }
    const std::vector<std::string_view> fields = rec::splitRow(l);
    if (fields.size() != columns)
      throw std::runtime_error(where + "the row has " + std::to_string(fields.size()) + " fields; expected " +
                               std::to_string(columns) + " (" + std::string(header) + ")");
    try {
      row(fields);
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(where + e.what());
    }
  }
  if (start == 0) throw std::runtime_error("'" + path.string() + "' is empty; expected the header '" + std::string(header) + "'");
  return true;
}

/// A file name from frames.csv: inside the recording's folder.
std::string imageField(std::string_view field, std::string_view column) {
  const fs::path p(field);
  bool up = false;
  for (const auto& part : p) up = up || part == "..";
  if (field.empty() || p.is_absolute() || up)
    throw std::invalid_argument(std::string(column) + " is '" + std::string(field) +
                                "'; expected a file inside the recording's folder (left/NNNNNN.png)");
  return std::string(field);
}

}  // namespace

class Playback : public Stage {
 public:
  static StageContract contract() {
    return StageContract("io.playback",
                         "Source: replays a recording of io.stereo_recorder (DIR/frames.csv, DIR/left/, DIR/right/, "
                         "DIR/truth.csv, DIR/joints.csv; see `rhecs describe io.stereo_recorder`): the views with their "
                         "recorded stamps, and the truth and joint readings of the frames that have them. Simulated "
                         "clock: every recorded frame in order. Realtime clock: on each tick the newest frame due by its "
                         "recorded stamps (frames it is late for are skipped and counted; a tick with no new frame emits "
                         "nothing). Source clock: each frame when it is due by its stamps. The run ends after the last frame "
                         "(use run.frames: 0). A folder or file that cannot be read, or a bad row, fails the run at start. "
                         "A recording of one camera gives `image` only.")
        .output<StereoImages>("images", "the recorded views, stamp_s as recorded (two-camera recordings)")
        .output<Image>("image", "the view of a one-camera recording, stamp_s as recorded")
        .output<GroundTruth>("truth", "the recorded ground truth (frames that have it)")
        .output<JointState>("joints", "the recorded joint readings (frames that have them)")
        .requiredParam<std::string>("directory", "the recording's folder")
        .param("preload", false, "decode every view at the start and keep them in memory (about 0.3 MB per grey "
               "640×480 view): a replay then costs what follows the camera only, for benchmarks and latency "
               "measurements; false: each view is read and decoded as it is played (2–3 ms)");
  }

  explicit Playback(const Config& c)
      : dir_(c.param<std::string>("directory")), realtime_(c.run().realtime), source_paced_(c.run().source_paced) {
    std::error_code ec;
    if (!fs::is_directory(dir_, ec))
      throw std::runtime_error("cannot open the recording '" + dir_.string() + "': " +
                               (fs::exists(dir_, ec) ? "not a folder" : "no such folder") +
                               "; a recording is the folder io.stereo_recorder writes (frames.csv, left/, right/)");
    readFrames();
    readCsv(dir_ / rec::kTruthFile, rec::kTruthHeader, true, [this](const auto& f) { addTruth(f); });
    readCsv(dir_ / rec::kJointsFile, rec::kJointsHeader, true, [this](const auto& f) { addJoints(f); });
    checkImagesExist();
    if (c.param<bool>("preload")) preload();
    c.log().info(formatted("replaying %zu frames (recorded frames %llu to %llu, %.3f s) from '%s'; truth for %zu, joints for %zu",
                           frames_.size(), static_cast<unsigned long long>(frames_.front().frame),
                           static_cast<unsigned long long>(frames_.back().frame), offset_s(frames_.size() - 1),
                           dir_.string().c_str(), truth_.size(), joints_.size()));
  }

  void process(Frame& f) override {
    if (next_ >= frames_.size()) {
      f.endOfStream();  // the recording is over: the run ends cleanly
      return;
    }
    std::size_t k = next_;
    if (realtime_ || source_paced_) {
      const auto now = std::chrono::steady_clock::now();
      if (!started_) first_tick_ = now, started_ = true;
      double elapsed_s = std::chrono::duration<double>(now - first_tick_).count();
      if (offset_s(k) > elapsed_s && source_paced_) {  // the source clock: wait for it, as for a camera
        std::this_thread::sleep_for(std::chrono::duration<double>(offset_s(k) - elapsed_s));
        elapsed_s = offset_s(k);
      }
      if (offset_s(k) > elapsed_s) {
        ++idle_ticks_;  // the next recorded frame is not due yet: nothing new on this tick
        return;
      }
      while (k + 1 < frames_.size() && offset_s(k + 1) <= elapsed_s) ++k;
      skipped_ += k - next_;
    }
    emit(f, frames_[k], k);
    next_ = k + 1;
    ++played_;
  }

  Metrics summary() const override {
    return {{"frames_played", static_cast<double>(played_)},
            {"frames_skipped", static_cast<double>(skipped_)},
            {"idle_ticks", static_cast<double>(idle_ticks_)},
            {"recorded_frames", static_cast<double>(frames_.size())}};
  }

 private:
  void readFrames() {
    readCsv(dir_ / rec::kFramesFile, rec::kFramesHeader, false, [this](const std::vector<std::string_view>& f) {
      RecordedFrame r;
      r.frame = rec::parseFrame(f[0], "frame");
      if (!frames_.empty() && r.frame <= frames_.back().frame)
        throw std::invalid_argument("frame " + std::to_string(r.frame) + " does not follow frame " +
                                    std::to_string(frames_.back().frame) + ": frames must increase");
      r.time_s = rec::parseDouble(f[1], "time_s");
      r.stamp_s[0] = rec::parseDouble(f[2], "stamp1_s");
      const bool mono = f[3].empty() && f[5].empty();  // a recording of one camera
      r.stamp_s[1] = mono ? r.stamp_s[0] : rec::parseDouble(f[3], "stamp2_s");
      // Realtime replay is paced by camera 1's stamps: they must not go back.
      if (!std::isfinite(r.stamp_s[0]) || (!frames_.empty() && r.stamp_s[0] < frames_.back().stamp_s[0]))
        throw std::invalid_argument("stamp1_s is " + std::string(f[2]) + ": stamps must be finite and never go back");
      r.file[0] = imageField(f[4], "left");
      if (!mono) r.file[1] = imageField(f[5], "right");
      frames_.push_back(std::move(r));
    });
    if (frames_.empty())
      throw std::runtime_error("the recording '" + dir_.string() + "' holds no frames (" + std::string(rec::kFramesFile) +
                               " has its header only)");
  }

  void addTruth(const std::vector<std::string_view>& f) {
    const std::uint64_t frame = rec::parseFrame(f[0], "frame");
    if (!truth_.empty() && frame < truth_.rbegin()->first)
      throw std::invalid_argument("frame " + std::to_string(frame) + " comes after frame " +
                                  std::to_string(truth_.rbegin()->first) + ": rows must be in frame order");
    GroundTruth& t = truth_[frame];
    FeatureTruth ft;
    ft.name = std::string(f[2]);
    if (ft.name.empty()) throw std::invalid_argument("feature is empty; expected a feature name");
    t.time_s = rec::parseDouble(f[1], "time_s");
    static constexpr std::string_view kXyz[] = {"x_m", "y_m", "z_m"}, kQ[] = {"q1_rad", "q2_rad", "q3_rad"};
    for (int k = 0; k < 3; ++k) ft.world_m[k] = rec::parseDouble(f[3 + k], kXyz[k]);
    for (int i = 0; i < 2; ++i) {
      const std::string n = std::to_string(i + 1);
      ft.pixel[i] = {rec::parseDouble(f[6 + 3 * i], "u" + n + "_px"), rec::parseDouble(f[7 + 3 * i], "v" + n + "_px")};
      ft.visible[i] = rec::parseBool(f[8 + 3 * i], "visible" + n);
    }
    for (int k = 0; k < 3; ++k) t.joints_rad[k] = rec::parseDouble(f[12 + k], kQ[k]);
    t.features.push_back(std::move(ft));
  }

  void addJoints(const std::vector<std::string_view>& f) {
    const std::uint64_t frame = rec::parseFrame(f[0], "frame");
    if (!joints_.empty() && frame <= joints_.rbegin()->first)
      throw std::invalid_argument("frame " + std::to_string(frame) + " does not follow frame " +
                                  std::to_string(joints_.rbegin()->first) + ": frames must increase");
    JointState q;
    static constexpr std::string_view kQ[] = {"q1_rad", "q2_rad", "q3_rad"}, kDq[] = {"dq1_rad_s", "dq2_rad_s", "dq3_rad_s"};
    for (int k = 0; k < 3; ++k) q.position_rad[k] = rec::parseDouble(f[2 + k], kQ[k]);
    for (int k = 0; k < 3; ++k) q.velocity_rad_s[k] = rec::parseDouble(f[5 + k], kDq[k]);
    q.grasping = rec::parseBool(f[8], "grasping");
    joints_[frame] = q;
  }

  /// At start, not when the frame comes: a replay that cannot finish should not begin.
  void checkImagesExist() const {
    for (const RecordedFrame& r : frames_)
      for (int i = 0; i < (r.mono() ? 1 : 2); ++i) {
        std::error_code ec;
        const fs::path p = dir_ / r.file[i];
        if (!fs::is_regular_file(p, ec))
          throw std::runtime_error("recorded frame " + std::to_string(r.frame) + ": the image '" + p.string() + "' is " +
                                   (fs::exists(p, ec) ? "not a regular file" : "missing") + " (listed in '" +
                                   (dir_ / rec::kFramesFile).string() + "')");
      }
  }

  Image loadView(const RecordedFrame& r, int i) const {
    const fs::path p = dir_ / r.file[i];
    const TextFile bytes = readTextFile(p.string(), kMaxImageBytes);
    const auto fail = [&](const std::string& why) {
      return std::runtime_error("recorded frame " + std::to_string(r.frame) + ": cannot read the image '" + p.string() + "': " + why);
    };
    if (!bytes.ok()) throw fail(bytes.error);
    const cv::Mat raw(1, static_cast<int>(bytes.text.size()), CV_8UC1, const_cast<char*>(bytes.text.data()));
    const cv::Mat m = cv::imdecode(raw, cv::IMREAD_UNCHANGED);
    if (m.empty()) throw fail("not a PNG (or JPEG, TIFF...) image OpenCV can decode");
    if (m.type() != CV_8UC1 && m.type() != CV_8UC3) throw fail("not 8-bit grey or BGR (" + std::to_string(m.channels()) + " channels)");
    return toImage(m, r.stamp_s[i]);
  }

  /// Every frame's views decoded now, two at a time, and shared with the packets played later.
  void preload() {
    views_.resize(frames_.size());
    for (std::size_t k = 0; k < frames_.size(); ++k) {
      const RecordedFrame& r = frames_[k];
      if (r.mono()) {
        views_[k] = Packet::of(loadView(r, 0));
        continue;
      }
      StereoImages s;
      forBothViews([&](int i) { s.view[i] = loadView(r, i); });
      views_[k] = Packet::of(std::move(s));
    }
  }

  void emit(Frame& f, const RecordedFrame& r, std::size_t k) {
    if (!views_.empty()) {
      f.outPacket(r.mono() ? "image" : "images", views_[k]);
    } else if (r.mono()) {
      f.out("image", loadView(r, 0));
    } else {
      StereoImages s;
      // Decoding is most of the work (~2–3 ms a 640×480 view): the two views on two cores.
      forBothViews([&](int i) { s.view[i] = loadView(r, i); });
      f.out("images", std::move(s));
    }
    if (auto t = truth_.find(r.frame); t != truth_.end()) f.out("truth", t->second);
    if (auto q = joints_.find(r.frame); q != joints_.end()) f.out("joints", q->second);
  }

  /// Recorded frame k's time after the first's, by camera 1's stamps.
  double offset_s(std::size_t k) const { return frames_[k].stamp_s[0] - frames_.front().stamp_s[0]; }

  fs::path dir_;
  bool realtime_, source_paced_;
  std::vector<RecordedFrame> frames_;
  std::map<std::uint64_t, GroundTruth> truth_;
  std::map<std::uint64_t, JointState> joints_;
  std::vector<Packet> views_;  // preload: each frame's views, decoded
  std::size_t next_ = 0;
  bool started_ = false;
  std::chrono::steady_clock::time_point first_tick_;
  std::uint64_t played_ = 0, skipped_ = 0, idle_ticks_ = 0;
};

RHECS_REGISTER_STAGE(Playback);

}  // namespace rhecs::io
