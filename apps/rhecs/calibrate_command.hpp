#pragma once
// `rhecs calibrate camera IMAGES...`, `rhecs calibrate stereo --left IMAGES... --right IMAGES...`,
// `rhecs calibrate convert IN OUT` and `rhecs calibrate system RECORDING ...` (issue 14). The work is in calibrate/calibrate.hpp; this parses and prints.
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
  std::string recording, rig, finger, out_rig, out_finger;  ///< system
  bool links = false, extrinsics = false, intrinsics = false;  ///< system
};

struct CalibrateCommands {
  CLI::App* calibrate = nullptr;
  CLI::App* camera = nullptr;
  CLI::App* stereo = nullptr;
  CLI::App* convert = nullptr;
  CLI::App* system = nullptr;
};
CalibrateCommands addCalibrate(CLI::App& app, Help& help, CalibrateArgs& args);

int cmdCalibrateCamera(const CalibrateArgs& args);
int cmdCalibrateStereo(const CalibrateArgs& args);
int cmdCalibrateConvert(const CalibrateArgs& args);
int cmdCalibrateSystem(const CalibrateArgs& args);

}  // namespace rhecs::app
