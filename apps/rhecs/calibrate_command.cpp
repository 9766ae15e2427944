#include "calibrate_command.hpp"

#include <cstdio>
#include <iostream>

#include "calibrate/calibrate.hpp"
#include "calibrate/system.hpp"
#include "calibration_formats.hpp"

namespace rhecs::app {

namespace {

void addPatternOptions(CLI::App* cmd, CalibrateArgs& a) {
  cmd->add_option("--pattern", a.pattern, "chessboard (default), circles or acircles (asymmetric)")
      ->option_text("KIND")
      ->check(CLI::IsMember({"chessboard", "circles", "acircles"}));
  cmd->add_option("--size", a.size, "inner corners (chessboard) or circles: per row x rows, e.g. 9x6")
      ->option_text("WxH")
      ->required();
  cmd->add_option("--square", a.square_m, "the square's side (circles: their spacing), metres")
      ->option_text("M")
      ->required()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--pitch-um", a.pitch_um, "nominal pixel pitch written to the file (default 7.5;\nonly f/pitch is measured)")
      ->option_text("UM")
      ->check(CLI::PositiveNumber);
}

const char* kPatternText = R"(Chessboards are found by findChessboardCorners + cornerSubPix, else findChessboardCornersSB;
circle grids by findCirclesGrid. The lens is OpenCV's k1 k2 p1 p2 k3. Prints each view's
reprojection RMS (px), the views not used and why (pattern not found; an outlier: RMS above 3x
the median, left out once and the camera solved again; '(outlier)' marks one above 3x the new
median, kept), the RMS and the fraction of the image the views cover. A picture of that coverage
(every point, a colour per view, each view's hull; black where nothing constrains the lens) is
written next to --output. The pixel pitch cannot be measured from images: the file takes
--pitch-um, focal_m = fy x pitch and scale_x = fx / fy. Exit status 0 when calibrated, 1 when
not (fewer than 3 usable views or pairs, an unreadable image: the reason is the last line),
2 bad usage.
)";

void addSystem(CalibrateCommands& c, Help& help, CalibrateArgs& a) {
  c.system = addCommand(*c.calibrate, "system", "the finger's base pose, joint offsets (and links, the right camera) from its motions");
  help.usage(c.system, "rhecs calibrate system RECORDING --rig RIG --finger FINGER [--out-rig F] [--out-finger F] [--links] [--extrinsics] [--intrinsics]");
  c.system->footer(R"(RECORDING is the folder a calibration pipeline wrote (its poses.csv: the joint readings and the
fingertip's pixels at each rest pose; pipelines/sim_calibrate_system.yaml), or such a csv. RIG is
the rig the poses were seen through (a rhecs rig file, or an OpenCV or ROS folder), FINGER the
finger file believed then. Levenberg-Marquardt on the fingertip's pixel error over both cameras
refines the finger's base position and orientation and its joint offsets; --links also its link
lengths l2..l4, --extrinsics also the right camera's pose relative to the left, --intrinsics also
each camera's focal length and image centre (--links with --extrinsics: refused, nothing fixes the
scale; with the simulator's large errors --links --intrinsics fits best). Prints each pose's
residuals, every parameter with its 1 sigma, the rms before and after. Writes the corrected rig
(--out-rig; default rig.yaml next to poses.csv) and finger (--out-finger; default finger.yaml),
each whole or not at all. Exit 0 when calibrated; 1 when refused (too few poses, a pose a camera
did not see, named; a parameter the poses do not constrain; a file that cannot be read: the reason
is the last line) and nothing is written; 2 bad usage.
)");
  c.system->add_option("RECORDING", a.recording, "the recording's folder, or its poses.csv")->required();
  c.system->add_option("--rig", a.rig, "the believed rig")->option_text("RIG")->required();
  c.system->add_option("--finger", a.finger, "the believed finger file")->option_text("FINGER")->required();
  c.system->add_option("--out-rig", a.out_rig, "the corrected rig file to write")->option_text("F");
  c.system->add_option("--out-finger", a.out_finger, "the corrected finger file to write")->option_text("F");
  c.system->add_flag("--links", a.links, "also refine the link lengths l2..l4 (l1 moves the tip as the base does)");
  c.system->add_flag("--extrinsics", a.extrinsics, "also refine the right camera's pose relative to the left");
  c.system->add_flag("--intrinsics", a.intrinsics, "also refine each camera's focal length and image centre");
}

}  // namespace

CalibrateCommands addCalibrate(CLI::App& app, Help& help, CalibrateArgs& a) {
  CalibrateCommands c;
  c.calibrate = addCommand(app, "calibrate", "calibrate a camera or a stereo rig from pattern images");
  help.usage(c.calibrate, "rhecs calibrate camera|stereo|convert|system ...");
  c.calibrate->footer("Calibrates from images of a chessboard or circle grid ('rhecs calibrate COMMAND --help').\n");
  c.calibrate->require_subcommand(0, 1);
  c.camera = addCommand(*c.calibrate, "camera", "one camera: intrinsics and lens");
  help.usage(c.camera, "rhecs calibrate camera IMAGES... --size WxH --square M [--pattern KIND] [--pitch-um UM] [--output CAMERA.yaml]");
  c.camera->footer(std::string(kPatternText) + R"(
--output writes a single-camera file: 'camera:' with a rig file's keys (no pose), then OpenCV's
camera_matrix and distortion_coefficients; and CAMERA.coverage.png. Without it nothing is written.
)");
  c.camera->add_option("IMAGES", a.images, "the views of the pattern")->option_text("IMAGES...");
  addPatternOptions(c.camera, a);
  c.camera->add_option("--output", a.output, "the camera file to write")->option_text("CAMERA.yaml");
  c.stereo = addCommand(*c.calibrate, "stereo", "a stereo rig: both cameras and their relative pose");
  help.usage(c.stereo, "rhecs calibrate stereo --left IMAGES... --right IMAGES... --size WxH --square M [--pattern KIND] [--pitch-um UM] --output RIG.yaml");
  c.stereo->footer(std::string(kPatternText) + R"(
Each camera is calibrated on its own views, then stereoCalibrate refines both and their relative
pose on the pairs (the i-th left with the i-th right) both cameras kept. Also prints the
stereo RMS, the baseline and each pair's RMS. Writes the rig file RIG.yaml (world frame = the left
camera's; lens: opencv) and RIG.left.coverage.png, RIG.right.coverage.png.
)");
  c.stereo->add_option("--left", a.left, "the left camera's views")->option_text("IMAGES...")->required();
  c.stereo->add_option("--right", a.right, "the right camera's, in the same order")->option_text("IMAGES...")->required();
  addPatternOptions(c.stereo, a);
  c.stereo->add_option("--output", a.output, "the rig file to write")->option_text("RIG.yaml")->required();
  c.convert = addCommand(*c.calibrate, "convert", "a rig's calibration from one tool's files to another's");
  help.usage(c.convert, "rhecs calibrate convert IN OUT [--to rhecs|opencv|ros] [--size WxH] [--pitch-um UM]");
  c.convert->footer(R"(IN is a rhecs rig file, or a folder with OpenCV's stereo_calib files (intrinsics.yml,
extrinsics.yml) or ROS camera_info files (left.yaml, right.yaml): which, is read off it. OUT is
written in --to's format (opencv and ros: a folder, created if missing). OpenCV's and ROS's files
hold no world frame (the left camera's is taken) and no pixel pitch (--pitch-um sets focal_m;
the pixels are unchanged); OpenCV's sample writes no image size (--size WxH). A Tsai lens is
written to OpenCV or ROS as the series of its q; the deviation is printed.
)");
  c.convert->add_option("IN", a.in, "the calibration to read")->required();
  c.convert->add_option("OUT", a.out, "where to write it")->required();
  c.convert->add_option("--to", a.to, "the format to write")->check(CLI::IsMember({"rhecs", "opencv", "ros"}));
  c.convert->add_option("--size", a.size, "the image size, for OpenCV files that hold none")->option_text("WxH");
  c.convert->add_option("--pitch-um", a.pitch_um, "nominal pixel pitch (µm) of OpenCV and ROS files")->check(CLI::PositiveNumber);
  addSystem(c, help, a);
  return c;
}

int cmdCalibrateConvert(const CalibrateArgs& a) {
  try {
    geometry::ForeignOptions o;
    o.pitch_m = a.pitch_um * 1e-6;
    if (!a.size.empty() && std::sscanf(a.size.c_str(), "%dx%d", &o.width_px, &o.height_px) != 2) {
      std::fprintf(stderr, "rhecs: --size '%s': expected WxH, e.g. 640x480\n", a.size.c_str());
      return 2;
    }
    const StereoRig rig = geometry::readCalibration(a.in, o);
    for (const std::string& note : geometry::writeCalibration(rig, geometry::calibrationFormatNamed(a.to), a.out))
      std::printf("note: %s\n", note.c_str());
    std::printf("wrote %s (%s)\n", a.out.c_str(), a.to.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rhecs: calibrate convert: %s\n", e.what());
    return 1;
  }
}

namespace {

void printCamera(const char* name, const calib::CameraCalibration& c, const char* rms_note = "") {
  std::printf("%s: %dx%d px, %zu views\n", name, c.size_px.width, c.size_px.height, c.views.size());
  for (const calib::ViewError& v : c.views) std::printf("  %-50s %8.4f px%s\n", v.path.c_str(), v.rms_px, v.outlier ? "  (outlier)" : "");
  for (const std::string& r : c.rejected) std::printf("  rejected %s\n", r.c_str());
  const cv::Mat& K = c.camera_matrix;
  const cv::Mat& D = c.distortion;
  std::printf("  fx %.3f fy %.3f px, centre (%.3f, %.3f) px, k1 %.6g k2 %.6g p1 %.6g p2 %.6g k3 %.6g\n", K.at<double>(0, 0),
              K.at<double>(1, 1), K.at<double>(0, 2), K.at<double>(1, 2), D.at<double>(0), D.at<double>(1), D.at<double>(2),
              D.at<double>(3), D.at<double>(4));
  std::printf("  RMS %.4f px%s, coverage %.1f %% of the image\n", c.rms_px, rms_note, 100 * c.coverage);
}

calib::Board board(const CalibrateArgs& a) {
  return calib::Board{calib::parsePattern(a.pattern), calib::parseSize(a.size), a.square_m};
}

}  // namespace

int cmdCalibrateCamera(const CalibrateArgs& a) {
  try {
    const calib::Board b = board(a);
    const calib::CameraCalibration c = calib::calibrateCamera(calib::detectPatterns(a.images, b), b);
    printCamera("camera", c);
    if (!a.output.empty()) {
      calib::saveCameraFile(a.output, c, a.pitch_um * 1e-6);
      const std::string png = calib::coveragePath(a.output, "");
      calib::writeCoveragePicture(png, c);
      std::printf("wrote %s, %s\n", a.output.c_str(), png.c_str());
    }
    return kOk;
  } catch (const std::exception& e) {
    std::fflush(stdout);
    std::cerr << "rhecs: calibration failed: " << e.what() << "\n";
    return kRunFailed;
  }
}

int cmdCalibrateStereo(const CalibrateArgs& a) {
  try {
    const calib::Board b = board(a);
    const calib::ImageSet left = calib::detectPatterns(a.left, b), right = calib::detectPatterns(a.right, b);
    const calib::StereoCalibration s = calib::calibrateStereo(left, right, b);
    printCamera("left camera", s.camera[0], " (alone; the lens above is the joint solve's)");
    printCamera("right camera", s.camera[1], " (alone; the lens above is the joint solve's)");
    std::printf("stereo: %zu pairs\n", s.pairs.size());
    for (const calib::ViewError& v : s.pairs) std::printf("  %-50s %8.4f px%s\n", v.path.c_str(), v.rms_px, v.outlier ? "  (outlier)" : "");
    for (const std::string& r : s.rejected) std::printf("  rejected %s\n", r.c_str());
    std::printf("  stereo RMS %.4f px, baseline %.6f m\n", s.rms_px, s.baseline_m);
    saveStereoRig(calib::toRig(s, a.pitch_um * 1e-6), a.output);
    const std::string png[2] = {calib::coveragePath(a.output, "left"), calib::coveragePath(a.output, "right")};
    for (int i = 0; i < 2; ++i) calib::writeCoveragePicture(png[i], s.camera[i]);
    std::printf("wrote %s, %s, %s\n", a.output.c_str(), png[0].c_str(), png[1].c_str());
    return kOk;
  } catch (const std::exception& e) {
    std::fflush(stdout);
    std::cerr << "rhecs: calibration failed: " << e.what() << "\n";
    return kRunFailed;
  }
}

int cmdCalibrateSystem(const CalibrateArgs& a) {
  try {
    const std::vector<FingertipObservation> poses = calib::readPoseLog(a.recording);
    const StereoRig rig = geometry::readCalibration(a.rig);
    const FingerKinematics finger = loadFingerKinematics(a.finger);
    SystemCalibrationOptions options;
    options.refine_links = a.links, options.refine_extrinsics = a.extrinsics, options.refine_intrinsics = a.intrinsics;
    const SystemCalibration result = calibrateSystem(poses, rig, finger, options);
    std::printf("%s", calib::systemReport(result).c_str());
    const std::string rig_out = a.out_rig.empty() ? calib::defaultOutput(a.recording, "rig.yaml") : a.out_rig;
    const std::string finger_out = a.out_finger.empty() ? calib::defaultOutput(a.recording, "finger.yaml") : a.out_finger;
    calib::writeSystemCalibration(result, rig_out, finger_out);
    std::printf("wrote %s, %s\n", rig_out.c_str(), finger_out.c_str());
    return kOk;
  } catch (const SystemCalibrationError& e) {
    std::fflush(stdout);
    std::cerr << "rhecs: calibrate system: refused: " << e.what() << "\n";
    return kRunFailed;
  } catch (const std::exception& e) {
    std::fflush(stdout);
    std::cerr << "rhecs: calibrate system: " << e.what() << "\n";
    return kRunFailed;
  }
}

}  // namespace rhecs::app
