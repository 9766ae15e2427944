#pragma once
// `rhecs calibrate camera|stereo` as functions (issue 14): pattern detection, OpenCV's
// calibrateCamera / stereoCalibrate, the coverage picture, the conversion into rhecs's camera
// model. No command line here: the tool parses and prints, the tests call these directly.
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "rhecs/domain/camera_model.hpp"
#include "rhecs/domain/stereo_rig.hpp"

namespace rhecs::calib {

/// Why a calibration could not be made (unreadable image, too few views, ...); the message says it.
struct CalibrationError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

enum class Pattern { Chessboard, Circles, AsymmetricCircles };

/// The target. `size`: inner corners (chessboard) or circles per row × rows. `spacing_m`: the
/// square's side, or the distance between neighbouring circle centres in a row (symmetric), or
/// between a row's circles / 2 and between rows (asymmetric, OpenCV's convention).
struct Board {
  Pattern pattern = Pattern::Chessboard;
  cv::Size size{9, 6};
  double spacing_m = 0.025;
  std::vector<cv::Point3f> objectPoints() const;  ///< z = 0, in the order the detector returns
};

Pattern parsePattern(const std::string& name);  ///< chessboard | circles | acircles; throws CalibrationError
cv::Size parseSize(const std::string& text);    ///< "WxH", both >= 2; throws CalibrationError

constexpr int kMinViews = 3;                    ///< fewer accepted views (or pairs) and we refuse
constexpr double kOutlierFactor = 3.0;          ///< a view above this × the median RMS is flagged

/// One image and its pattern, found or not.
struct Detection {
  std::string path;
  bool found = false;
  std::string method;  ///< which detector found it ("sb", "classic+subpix", "circles")
  std::vector<cv::Point2f> points_px;
};

struct ImageSet {
  cv::Size size_px;
  std::vector<Detection> views;
};

/// Reads every image (grey) and looks for the pattern. Throws CalibrationError naming the file
/// when one cannot be read or is not the size of the first.
ImageSet detectPatterns(const std::vector<std::string>& paths, const Board& board);
/// One grey image's pattern: chessboard by findChessboardCorners + cornerSubPix, else
/// findChessboardCornersSB (on opencv-doc's views SB's corners led calibrateCamera astray: fx
/// 1004 px); circles by findCirclesGrid.
Detection detectPattern(const cv::Mat& grey, const Board& board);

struct ViewError {
  std::string path;
  double rms_px = 0;
  bool outlier = false;  ///< rms > kOutlierFactor × the median of the views
};

struct CameraCalibration {
  cv::Size size_px;
  cv::Mat camera_matrix;  ///< 3×3, CV_64F
  cv::Mat distortion;     ///< k1 k2 p1 p2 k3, 1×5, CV_64F
  double rms_px = 0;
  std::vector<ViewError> views;                      ///< the accepted views
  std::vector<std::string> rejected;                 ///< "path: why", the others
  std::vector<std::vector<cv::Point2f>> points_px;   ///< per accepted view, for the coverage picture
  double coverage = 0;                               ///< fraction of the image inside the union of the views' hulls
};

/// calibrateCamera (k1 k2 p1 p2 k3) on the views where the pattern was found. Throws
/// CalibrationError when fewer than kMinViews are left.
CameraCalibration calibrateCamera(const ImageSet& images, const Board& board);

struct StereoCalibration {
  CameraCalibration camera[2];  ///< left, right: each refined by the joint solve
  cv::Mat R, T;                 ///< x_right = R x_left + T (OpenCV's convention), metres
  double rms_px = 0;            ///< over both cameras' points of every pair
  double baseline_m = 0;
  std::vector<ViewError> pairs;       ///< per pair: the RMS over both images; path = the left image
  std::vector<std::string> rejected;  ///< pairs not used, and why
};

/// Each camera calibrated alone on its own views, then stereoCalibrate on the pairs where both
/// found the pattern, refining everything from there (CALIB_USE_INTRINSIC_GUESS). Throws
/// CalibrationError when fewer than kMinViews pairs are left or the lists differ in length.
StereoCalibration calibrateStereo(const ImageSet& left, const ImageSet& right, const Board& board);

/// Fraction of the image covered by the union of the views' convex hulls.
double coverageFraction(cv::Size size_px, const std::vector<std::vector<cv::Point2f>>& views);
/// The picture: every point of every view (a colour per view), each view's hull, on black.
cv::Mat coveragePicture(cv::Size size_px, const std::vector<std::vector<cv::Point2f>>& views);
/// Writes coveragePicture as PNG; throws CalibrationError when it cannot.
void writeCoveragePicture(const std::string& path, const CameraCalibration& camera);

/// OpenCV's camera in rhecs's model: a nominal square pixel pitch (it cannot be measured from
/// images; only f/pitch matters to every projection), focal_m = fy · pitch, scale_x = fx / fy,
/// the centre, the size, lens opencv with the five coefficients.
TsaiIntrinsics toIntrinsics(const CameraCalibration& camera, double pitch_m);
/// World frame = the left camera's: left R = I, T = 0; right R = R_cvᵀ, T = T_cv, since rhecs's
/// x_c = Rᵀ x_w + T and OpenCV's x_right = R_cv x_left + T_cv.
StereoRig toRig(const StereoCalibration& stereo, double pitch_m);

/// A single camera's file: `camera:` with the keys of a rig file's camera (no pose), then
/// OpenCV's camera_matrix and distortion_coefficients and the RMS, for reference. Whole or not at all.
void saveCameraFile(const std::string& path, const CameraCalibration& camera, double pitch_m);
std::string cameraFileYaml(const CameraCalibration& camera, double pitch_m);

/// "RIG.yaml" + "left" → "RIG.left.coverage.png" (next to it); an empty tag → "RIG.coverage.png".
std::string coveragePath(const std::string& output, const std::string& tag);

}  // namespace rhecs::calib
