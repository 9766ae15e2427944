// bench_io: what io.stereo_recorder's choice of lossless format costs per 640×480 grey view of
// the simulated rig (noise σ = 2): PNG with OpenCV's default settings (zlib level 1, RLE strategy:
// what the recorder writes), PNG at explicit zlib levels (which switch to zlib's default
// strategy), FFV1 in Matroska through cv::VideoWriter; and the PNG decode io.playback does.
//
//   cmake --build build --target bench_io && build/bin/bench_io
#include <benchmark/benchmark.h>

#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <vector>

#include "image_mat.hpp"
#include "rhecs/domain/stereo_rig.hpp"
#include "scene.hpp"

using namespace rhecs;

namespace {

/// Frame `frame` of camera 1's view, the finger a little further on each frame.
cv::Mat view(std::uint64_t frame) {
  static const StereoRig rig = DefaultRig::rig();
  static const FingerKinematics finger;
  static sim::CameraRenderer renderer(sim::SceneLayout{}, 1);
  sim::SceneState scene;
  scene.joints_rad = {0.1 + 0.002 * static_cast<double>(frame), 0.6, -0.9};
  sim::RenderOptions opt;
  opt.noise_sigma = 2.0;
  Image im;
  renderer.render(rig.camera[0], finger, scene, opt, frame, im);
  return asMat(im).clone();
}
const std::vector<cv::Mat>& views() {
  static const std::vector<cv::Mat> v = [] {
    std::vector<cv::Mat> out;
    for (std::uint64_t f = 0; f < 16; ++f) out.push_back(view(f));
    return out;
  }();
  return v;
}

/// range(0): −1 OpenCV's default settings, else the zlib level.
void PngEncode(benchmark::State& state) {
  const int level = static_cast<int>(state.range(0));
  const std::vector<int> params = level < 0 ? std::vector<int>{} : std::vector<int>{cv::IMWRITE_PNG_COMPRESSION, level};
  std::vector<std::uint8_t> png;
  std::size_t i = 0, bytes = 0;
  for (auto _ : state) {
    cv::imencode(".png", views()[i++ % views().size()], png, params);
    bytes += png.size();
  }
  state.counters["kB_per_view"] = static_cast<double>(bytes) / 1024.0 / static_cast<double>(state.iterations());
  state.SetLabel(level < 0 ? "OpenCV default (level 1, RLE)" : "zlib level " + std::to_string(level));
}
BENCHMARK(PngEncode)->Arg(-1)->Arg(0)->Arg(1)->Arg(3)->Arg(6)->Arg(9)->Unit(benchmark::kMillisecond)->UseRealTime();

void PngDecode(benchmark::State& state) {
  std::vector<std::uint8_t> png;
  cv::imencode(".png", views()[0], png);
  for (auto _ : state) benchmark::DoNotOptimize(cv::imdecode(png, cv::IMREAD_UNCHANGED).data);
  state.SetLabel("OpenCV default");
}
BENCHMARK(PngDecode)->Unit(benchmark::kMillisecond)->UseRealTime();

void Ffv1Encode(benchmark::State& state) {
  const std::string path = (std::filesystem::temp_directory_path() / "rhecs_bench_io_ffv1.mkv").string();
  cv::VideoWriter writer(path, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('F', 'F', 'V', '1'), 60, views()[0].size(), false);
  if (!writer.isOpened()) {
    state.SkipWithError("OpenCV cannot write FFV1 here (no FFmpeg backend)");
    return;
  }
  std::size_t i = 0;
  for (auto _ : state) writer.write(views()[i++ % views().size()]);
  writer.release();
  state.counters["kB_per_view"] =
      static_cast<double>(std::filesystem::file_size(path)) / 1024.0 / static_cast<double>(state.iterations());
  std::filesystem::remove(path);
  state.SetLabel("FFV1 (.mkv), one stream");
}
BENCHMARK(Ffv1Encode)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
