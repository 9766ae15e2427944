// io.preview: the newest frame as a PNG file that an image viewer shows live (`feh --reload 0.2
// FILE`, eog, a browser): replaced whole (written aside, renamed over) at most rate_hz times a
// second of wall time, by a thread of its own, so that a viewer never reads half a file and
// the graph never waits for a PNG encoder or a disk.
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <thread>
#include <vector>

#include "image_mat.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/engine/output_file.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::io {

class Preview : public Stage {
 public:
  static StageContract contract() {
    return StageContract("io.preview",
                         "Sink: writes the newest frame to FILE (PNG), replacing it whole at most rate_hz times a second, "
                         "on a thread of its own, for an image viewer that reloads it (feh --reload 0.2 FILE). Connect "
                         "`image` (one camera) or `images` (both views side by side).")
        .optionalInput<Image>("image", "one camera's frame")
        .optionalInput<StereoImages>("images", "two views, shown side by side")
        .param("file", std::string("preview.png"), "the PNG to replace (its folder is created)")
        .param("rate_hz", 5.0, "most replacements per second of wall time").range(0.01, 100).unit("Hz");
  }
  explicit Preview(const Config& c) : file_(c.param<std::string>("file")), period_s_(1.0 / c.param<double>("rate_hz")), log_(c.log()) {
    const std::filesystem::path folder = std::filesystem::path(file_).parent_path();
    std::error_code ec;
    if (!folder.empty() && !std::filesystem::create_directories(folder, ec) && ec)
      throw std::runtime_error("cannot create the folder of '" + file_ + "': " + ec.message());
    writer_ = std::thread([this] { writeLoop(); });
  }
  ~Preview() override { stopWriter(); }

  void process(Frame& f) override {
    const Image* one = f.tryIn<Image>("image");
    const StereoImages* two = f.tryIn<StereoImages>("images");
    if (!one && !two) return;
    const auto now = std::chrono::steady_clock::now();
    if (handed_ > 0 && std::chrono::duration<double>(now - last_).count() < period_s_) return;
    cv::Mat shown;  // a copy: the writer outlives this frame's packets
    if (one) asMat(*one).copyTo(shown);
    else cv::hconcat(asMat(two->view[0]), asMat(two->view[1]), shown);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      pending_ = std::move(shown);  // a newer frame replaces one the writer has not taken yet
    }
    wake_.notify_one();
    last_ = now, ++handed_;
  }
  void close() override { stopWriter(); }
  Metrics summary() const override {
    std::lock_guard<std::mutex> lock(mutex_);
    return {{"previews_written", static_cast<double>(written_)}};
  }

 private:
  void writeLoop() {
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      wake_.wait(lock, [&] { return stop_ || pending_; });
      if (!pending_) return;  // stopped, everything handed over written
      cv::Mat shown = std::move(*pending_);
      pending_.reset();
      lock.unlock();
      const bool ok = write(shown);
      lock.lock();
      written_ += ok;
    }
  }
  bool write(const cv::Mat& shown) const {
    std::vector<std::uint8_t> png;
    try {  // level 1: a preview is replaced often and read once
      if (!cv::imencode(".png", shown, png, {cv::IMWRITE_PNG_COMPRESSION, 1})) throw std::runtime_error("cannot encode as PNG");
      writeFileAtomically(file_, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
      return true;
    } catch (const std::exception& e) {  // a preview is not a result: said, and the run goes on
      log_.warn("preview '" + file_ + "' not written: " + e.what());
      return false;
    }
  }
  void stopWriter() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_one();
    if (writer_.joinable()) writer_.join();
  }

  std::string file_;
  double period_s_;
  Logger log_;
  std::chrono::steady_clock::time_point last_;
  std::uint64_t handed_ = 0, written_ = 0;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::optional<cv::Mat> pending_;
  bool stop_ = false;
  std::thread writer_;
};

RHECS_REGISTER_STAGE(Preview);

}  // namespace rhecs::io
