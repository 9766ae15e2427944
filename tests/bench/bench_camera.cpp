// bench_camera: what the camera sources cost per frame, through the engine (a pipeline of one
// camera.capture stage, every frame in order) against cv::VideoCapture alone in a loop reading the
// same data, in the same run; the ratio is the figure (goal ≤ 1.1).
//
//   cmake --build build --target bench_camera && build/bin/bench_camera
//
// Data at 640×480 made at start in a temporary folder: a PNG image sequence (OpenCV's CAP_IMAGES
// is the reference), an MJPG video (FFmpeg), and GStreamer's videotestsrc (unsynchronised, so the
// pipeline runs as fast as it is read).
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "rhecs/engine/engine.hpp"
#include "rhecs/engine/registry.hpp"

namespace {

namespace fs = std::filesystem;
constexpr int kFrames = 200;

rhecs::Registry& registry() {
  static rhecs::Registry r;
  static bool loaded = (r.loadPlugins({RHECS_PLUGIN_DIR}), true);
  (void)loaded;
  return r;
}

/// The benchmark's data, made once: kFrames frames of a moving gradient with noise.
struct Data {
  fs::path dir = fs::temp_directory_path() / ("rhecs_bench_camera_" + std::to_string(::getpid()));
  std::string sequence = (dir / "frame_%04d.png").string();
  std::string video = (dir / "clip.avi").string();
  std::string gstreamer = "videotestsrc num-buffers=" + std::to_string(kFrames) + " pattern=ball ! "
                          "video/x-raw,width=640,height=480,format=BGR ! appsink sync=false";
  Data() {
    fs::create_directories(dir);
    cv::VideoWriter w(video, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30.0, cv::Size(640, 480), true);
    cv::Mat frame(480, 640, CV_8UC3), noise(480, 640, CV_8UC3);
    for (int n = 0; n < kFrames; ++n) {
      for (int y = 0; y < 480; ++y)
        for (int x = 0; x < 640; ++x) frame.at<cv::Vec3b>(y, x) = cv::Vec3b((x + n) % 256, (y + 2 * n) % 256, (x + y) % 256);
      cv::randn(noise, 0, 8);
      frame += noise;
      cv::imwrite(cv::format(sequence.c_str(), n), frame);
      w.write(frame);
    }
  }
  ~Data() { fs::remove_all(dir); }
};

Data& data() {
  static Data d;
  return d;
}

double secondsOf(const std::function<void()>& f) {
  const auto t0 = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// cv::VideoCapture alone: read every frame, as BGR, and touch it.
int readWithOpenCv(const std::string& uri, int api) {
  cv::VideoCapture c(uri, api);
  if (!c.isOpened()) throw std::runtime_error("OpenCV cannot open " + uri);
  int n = 0;
  for (cv::Mat m; c.read(m); ++n) benchmark::DoNotOptimize(m.data[0]);
  return n;
}

/// The same through a pipeline of one camera.capture stage.
int readWithRhecs(const std::string& uri) {
  const std::string yaml = "stages:\n  camera: { type: camera.capture, params: { uri: \"" + uri + "\", mode: bgr } }\nrun: { frames: 0 }\n";
  auto l = rhecs::loadPipelineText(yaml, "bench_camera.yaml", registry());
  if (!l.ok()) throw std::runtime_error(l.errors.front().str());
  rhecs::Engine engine(*l.pipeline);
  const rhecs::RunResult r = engine.run();
  if (r.status != rhecs::RunStatus::Completed) throw std::runtime_error(r.error);
  for (const auto& [key, value] : r.stats.stages.front().summary)
    if (key == "frames_delivered") return static_cast<int>(value);
  throw std::runtime_error("camera.capture gave no frames_delivered");
}

void compare(benchmark::State& state, const std::string& uri, int api) {
  double cv_s = 0, rhecs_s = 0;
  int n_cv = 0, n_rhecs = 0;
  for (auto _ : state) {
    // Alternating, so that both see the same machine (this VM's speed varies 2×).
    cv_s += secondsOf([&] { n_cv += readWithOpenCv(uri, api); });
    rhecs_s += secondsOf([&] { n_rhecs += readWithRhecs(uri); });
  }
  if (n_cv != n_rhecs) state.SkipWithError(("frame counts differ: OpenCV " + std::to_string(n_cv) + ", rhecs " + std::to_string(n_rhecs)).c_str());
  state.counters["opencv_us_per_frame"] = cv_s / n_cv * 1e6;
  state.counters["rhecs_us_per_frame"] = rhecs_s / n_rhecs * 1e6;
  state.counters["rhecs_fps"] = n_rhecs / rhecs_s;
  state.counters["ratio"] = rhecs_s / cv_s;
}

void ImageSequence(benchmark::State& state) { compare(state, data().sequence, cv::CAP_IMAGES); }
void VideoFile(benchmark::State& state) { compare(state, data().video, cv::CAP_FFMPEG); }
void Gstreamer(benchmark::State& state) { compare(state, data().gstreamer, cv::CAP_GSTREAMER); }
BENCHMARK(ImageSequence)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(VideoFile)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(Gstreamer)->Unit(benchmark::kMillisecond)->Iterations(5);

}  // namespace

BENCHMARK_MAIN();
