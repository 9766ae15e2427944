// io.preview: the newest frame as a PNG file that an image viewer shows live (`feh --reload 0.2
// FILE`, eog, a browser): replaced whole at most rate_hz times a second of wall time, so a
// viewer never reads half a file and a fast replay is not slowed by the preview.
#include <chrono>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "rhecs/domain/types.hpp"
#include "rhecs/engine/output_file.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::io {

class Preview : public Stage {
 public:
  static StageContract contract() {
    return StageContract("io.preview",
                         "Sink: writes the newest frame to FILE (PNG), replacing it whole at most rate_hz times a second, "
                         "for an image viewer that reloads it (feh --reload 0.2 FILE). Connect `image` (one camera) or "
                         "`images` (both views side by side).")
        .optionalInput<Image>("image", "one camera's frame")
        .optionalInput<StereoImages>("images", "two views, shown side by side")
        .param("file", std::string("preview.png"), "the PNG to replace (its folder is created)")
        .param("rate_hz", 5.0, "most replacements per second of wall time").range(0.01, 100).unit("Hz");
  }
  explicit Preview(const Config& c) : file_(c.param<std::string>("file")), period_(1.0 / c.param<double>("rate_hz")) {}

  void process(Frame& f) override {
    const Image* one = f.tryIn<Image>("image");
    const StereoImages* two = f.tryIn<StereoImages>("images");
    if (!one && !two) return;  // nothing this frame (or neither input connected: validation says so)
    const auto now = std::chrono::steady_clock::now();
    if (written_ > 0 && std::chrono::duration<double>(now - last_).count() < period_) return;
    cv::Mat shown;
    if (one) shown = wrap(*one);
    else cv::hconcat(wrap(two->view[0]), wrap(two->view[1]), shown);
    std::vector<std::uint8_t> png;
    // Compression level 1: a preview is replaced often and read once.
    if (!cv::imencode(".png", shown, png, {cv::IMWRITE_PNG_COMPRESSION, 1}))
      throw std::runtime_error("cannot encode the preview as PNG");
    writeFileAtomically(file_, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
    last_ = now, ++written_;
  }
  Metrics summary() const override { return {{"previews_written", static_cast<double>(written_)}}; }

 private:
  static cv::Mat wrap(const Image& im) {
    return cv::Mat(im.height, im.width, im.channels == 3 ? CV_8UC3 : CV_8UC1, const_cast<std::uint8_t*>(im.pixels.data()));
  }
  std::string file_;
  double period_;
  std::chrono::steady_clock::time_point last_;
  std::uint64_t written_ = 0;
};

RHECS_REGISTER_STAGE(Preview);

}  // namespace rhecs::io
