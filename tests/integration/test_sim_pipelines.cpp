// Simulator pipelines run by the engine: determinism, motion blur, the recorder's output.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "pipeline_helpers.hpp"
#include "rhecs/engine/output_file.hpp"

namespace fs = std::filesystem;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// Runs pipelines/sim_view.yaml with overrides, recording into `dir`.
rhecs::RunResult runSimView(const fs::path& dir, std::vector<std::string> overrides) {
  fs::remove_all(dir);
  overrides.push_back("stages.record.params.directory=" + dir.string());
  return rhecs::test::runPipelineFile("sim_view.yaml", overrides);
}

const fs::path kScratch = fs::temp_directory_path() / ("rhecs_sim_" + std::to_string(::getpid()));

}  // namespace

TEST(SimPipelines, SimViewIsBitIdenticalRunToRun) {
  const std::vector<std::string> o = {"run.frames=24", "stages.record.params.every_n=4"};
  ASSERT_EQ(runSimView(kScratch / "a", o).status, rhecs::RunStatus::Completed);
  ASSERT_EQ(runSimView(kScratch / "b", o).status, rhecs::RunStatus::Completed);
  int images = 0;
  for (const auto& e : fs::recursive_directory_iterator(kScratch / "a")) {
    if (!e.is_regular_file()) continue;
    const fs::path other = kScratch / "b" / fs::relative(e.path(), kScratch / "a");
    ASSERT_TRUE(fs::exists(other)) << other;
    EXPECT_EQ(slurp(e.path()), slurp(other)) << e.path();
    images += e.path().extension() == ".png";
  }
  EXPECT_EQ(images, 2 * 6);  // frames 0, 4, ..., 20, both views
  // The truth log has 4 features per frame, and the finger moved along the script.
  std::ifstream csv(kScratch / "a" / "truth.csv");
  std::string header, line;
  std::getline(csv, header);
  EXPECT_EQ(header.rfind("frame,time_s,feature,x_m", 0), 0u);
  int rows = 0;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 24 * 4);
  // A different seed gives different noise.
  ASSERT_EQ(runSimView(kScratch / "c", {"run.frames=1", "resources.world.params.seed=2"}).status, rhecs::RunStatus::Completed);
  EXPECT_NE(slurp(kScratch / "a" / "left" / "000000.png"), slurp(kScratch / "c" / "left" / "000000.png"));
}

TEST(SimPipelines, TheStereoRecorderLeavesWholeFilesAndRefusesASecondRunIntoItsFolder) {
  // It wrote truth.csv and the images in place (a stop left half a file) and took no lock.
  const fs::path dir = kScratch / "whole";
  ASSERT_EQ(runSimView(dir, {"run.frames=7", "stages.record.params.every_n=6"}).status, rhecs::RunStatus::Completed);
  std::vector<std::string> names;
  for (const auto& e : fs::recursive_directory_iterator(dir)) names.push_back(fs::relative(e.path(), dir).string());
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"frames.csv", "joints.csv", "left", "left/000000.png", "left/000006.png", "right",
                                             "right/000000.png", "right/000006.png", "truth.csv"}));  // no .partial, no .tmp
  for (const char* view : {"left", "right"}) {
    const cv::Mat image = cv::imread((dir / view / "000006.png").string(), cv::IMREAD_UNCHANGED);
    EXPECT_EQ(image.cols, 640);
    EXPECT_EQ(image.rows, 480);
  }
  // frames.csv lists the two recorded frames, with their stamps (the simulated frame times) and files.
  EXPECT_EQ(slurp(dir / "frames.csv"), "frame,time_s,stamp1_s,stamp2_s,left,right\n"
                                       "0,0,0,0,left/000000.png,right/000000.png\n"
                                       "6,0.1,0.1,0.1,left/000006.png,right/000006.png\n");
  // Another run holds the folder's truth.csv: this one is refused at its start, naming it.
  fs::remove_all(dir);
  rhecs::OutputFile held((dir / "truth.csv").string());
  const fs::path again = dir;
  std::vector<std::string> o = {"run.frames=2", "stages.record.params.directory=" + again.string()};
  const rhecs::RunResult r = rhecs::test::runPipelineFile("sim_view.yaml", o);
  ASSERT_EQ(r.status, rhecs::RunStatus::Failed);
  EXPECT_NE(r.error.find("another run is writing '" + (dir / "truth.csv").string() + "'"), std::string::npos) << r.error;
}

TEST(SimPipelines, MotionBlurSmearsTheMovingTipMarker) {
  // A fast script: the finger moves ~5 px per frame, more than the blur-free edge width.
  const std::vector<std::string> fast = {"run.frames=13", "stages.record.params.every_n=12", "stages.script.params.segment_s=0.1",
                                         "stages.cameras.params.noise_sigma=0"};
  std::vector<std::string> blurred = fast;
  blurred.push_back("stages.cameras.params.motion_blur_samples=8");
  ASSERT_EQ(runSimView(kScratch / "sharp", fast).status, rhecs::RunStatus::Completed);
  ASSERT_EQ(runSimView(kScratch / "blur", blurred).status, rhecs::RunStatus::Completed);
  const cv::Mat sharp = cv::imread((kScratch / "sharp" / "left" / "000012.png").string(), cv::IMREAD_GRAYSCALE);
  const cv::Mat blur = cv::imread((kScratch / "blur" / "left" / "000012.png").string(), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(sharp.empty());
  ASSERT_EQ(sharp.size(), blur.size());
  // The sharp image has the marker's full brightness (250) somewhere; smeared over ~5 px, the
  // blurred marker (about 14 px across) keeps fewer such pixels, and the images differ only
  // where the finger was.
  auto brightPixels = [](const cv::Mat& m) { return cv::countNonZero(m >= 245); };
  EXPECT_GT(brightPixels(sharp), 0);
  EXPECT_LT(brightPixels(blur), brightPixels(sharp));
  cv::Mat diff;
  cv::absdiff(sharp, blur, diff);
  EXPECT_GT(cv::countNonZero(diff > 10), 20);
  EXPECT_LT(cv::countNonZero(diff > 10), sharp.total() / 50);
}
