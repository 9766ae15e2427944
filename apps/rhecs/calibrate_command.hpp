#pragma once
// `rhecs calibrate camera IMAGES...` and `rhecs calibrate stereo --left IMAGES... --right IMAGES...`
// (issue 14). The work is in calibrate/calibrate.hpp; this parses and prints.
#include <string>
#include <vector>

#include "cli.hpp"

namespace rhecs::app {

struct CalibrateArgs {
  std::vector<std::string> images, left, right;
  std::string pattern = "chessboard", size, output;
  double square_m = 0;
  double pitch_um = 7.5;  ///< nominal pixel pitch: the project's default camera's (domain/README.md §2.6)
  std::string in, out, to = "rhecs";  ///< convert
};

struct CalibrateCommands {
  CLI::App* calibrate = nullptr;
  CLI::App* camera = nullptr;
  CLI::App* stereo = nullptr;
  CLI::App* convert = nullptr;
};
CalibrateCommands addCalibrate(CLI::App& app, Help& help, CalibrateArgs& args);

int cmdCalibrateCamera(const CalibrateArgs& args);
int cmdCalibrateStereo(const CalibrateArgs& args);
int cmdCalibrateConvert(const CalibrateArgs& args);

}  // namespace rhecs::app
