#pragma once
// A stereo rig's calibration in the files other tools use, read and written:
//  * OpenCV's `stereo_calib` sample layout: intrinsics.yml (M1 D1 M2 D2) and extrinsics.yml
//    (R T, and the rectification R1 R2 P1 P2 Q the sample writes beside them), cv::FileStorage;
//  * ROS camera_info YAML (camera_calibration_parsers: image_width, image_height, camera_name,
//    camera_matrix, distortion_model plumb_bob, distortion_coefficients, rectification_matrix,
//    projection_matrix), one file per camera of the pair;
//  * and rhecs's own rig file (stereo_rig.hpp).
// Those files know no world frame: read, the world is the left camera's frame (R = I, T = 0);
// written, the rig is first re-expressed so (relativeToLeft). They know no pixel pitch either:
// a nominal one sets focal_m (f = fy · pitch), the pixels unchanged. A camera with Tsai's lens is
// written with the series of its q (k1 = −q f², k2 = 3 q² f⁴, k3 = −12 q³ f⁶), whose largest
// deviation over the image is reported.
#include <opencv2/core/matx.hpp>
#include <string>
#include <vector>

#include "rhecs/domain/stereo_rig.hpp"

namespace rhecs::geometry {

enum class CalibrationFormat {
  Rhecs,   ///< one rig file
  OpenCv,  ///< a folder with intrinsics.yml and extrinsics.yml
  Ros,     ///< a folder with left.yaml and right.yaml
};

/// "rhecs", "opencv", "ros"; throws std::invalid_argument naming the valid ones.
CalibrationFormat calibrationFormatNamed(const std::string& name);

/// What a foreign file does not hold.
struct ForeignOptions {
  double pitch_m = 6.0e-6;  ///< nominal pixel pitch: f = fy · pitch (only focal_m depends on it)
  int width_px = 0, height_px = 0;  ///< OpenCV's files hold no image size: required to read them
};

/// The format of `path`: a folder holding intrinsics.yml (OpenCV) or left.yaml (ROS), else a rig
/// file. Throws std::runtime_error naming the path when it is neither.
CalibrationFormat detectCalibrationFormat(const std::string& path);

/// Reads a rig from `path` (a file or a folder, as detectCalibrationFormat says). Errors name the
/// file and the key (and its line where the format has lines).
StereoRig readCalibration(const std::string& path, const ForeignOptions& options = {});

/// Writes `rig` to `path` in `format` (a folder for OpenCV and ROS, created if missing; each file
/// whole or not at all). Returns notes for the user (a Tsai lens's series and its deviation).
std::vector<std::string> writeCalibration(const StereoRig& rig, CalibrationFormat format, const std::string& path);

/// The rig with its world frame moved to the left camera's: the same pixels for every point
/// expressed in that frame.
StereoRig relativeToLeft(const StereoRig& rig);

/// OpenCV's coefficients for a camera: its own, or the series of its Tsai q. `deviation_px`: the
/// series' largest distance from Tsai's model over the image (0 for an OpenCV lens).
OpenCvDistortion openCvCoefficients(const CameraModel& camera, double* deviation_px = nullptr);

/// rhecs's intrinsics of an OpenCV camera (K, and k1 k2 p1 p2 [k3 …]): OpenCV's lens,
/// f = fy · pitch, sx = fx / fy (domain/README.md §8). Throws std::runtime_error naming `where` for
/// a matrix that is no camera matrix, a skew, or a rational/thin-prism/tilt term ≠ 0.
TsaiIntrinsics intrinsicsFromOpenCv(const cv::Matx33d& K, const std::vector<double>& D, int width_px, int height_px,
                                    double pitch_m, const std::string& where);

/// The right camera's pose, the world at the left camera: from OpenCV's x_c2 = R x_c1 + T to
/// eq. 4's x_c = R_rhecsᵀ x_w + T_rhecs, R_rhecs = Rᵀ, T_rhecs = T. Throws naming `where` unless R
/// is a rotation.
CameraPose poseFromOpenCv(const cv::Matx33d& R, const cv::Vec3d& T, const std::string& where);

}  // namespace rhecs::geometry
