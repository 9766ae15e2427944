#include "calibrate.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "calibration_formats.hpp"
#include "rhecs/engine/output_file.hpp"

namespace rhecs::calib {

std::vector<cv::Point3f> Board::objectPoints() const {
  std::vector<cv::Point3f> out;
  const auto s = static_cast<float>(spacing_m);
  for (int row = 0; row < size.height; ++row)
    for (int col = 0; col < size.width; ++col) {
      // The asymmetric grid's rows are shifted by half a step: OpenCV's own layout (samples/cpp/calibration.cpp).
      const float x = pattern == Pattern::AsymmetricCircles ? static_cast<float>(2 * col + row % 2) * s : static_cast<float>(col) * s;
      out.emplace_back(x, static_cast<float>(row) * s, 0.f);
    }
  return out;
}

Pattern parsePattern(const std::string& name) {
  if (name == "chessboard") return Pattern::Chessboard;
  if (name == "circles") return Pattern::Circles;
  if (name == "acircles") return Pattern::AsymmetricCircles;
  throw CalibrationError("unknown pattern '" + name + "' (chessboard, circles or acircles)");
}

cv::Size parseSize(const std::string& text) {
  int w = 0, h = 0;
  char end = 0;
  if (std::sscanf(text.c_str(), "%dx%d%c", &w, &h, &end) != 2 || w < 2 || h < 2)
    throw CalibrationError("--size needs WxH with both >= 2 (e.g. 9x6 inner corners), not '" + text + "'");
  return {w, h};
}

Detection detectPattern(const cv::Mat& grey, const Board& board) {
  Detection d;
  if (board.pattern != Pattern::Chessboard) {
    const int flags = board.pattern == Pattern::Circles ? cv::CALIB_CB_SYMMETRIC_GRID : cv::CALIB_CB_ASYMMETRIC_GRID;
    d.found = cv::findCirclesGrid(grey, board.size, d.points_px, flags);
    d.method = "circles";
    return d;
  }
  // The classic detector + cornerSubPix first, as OpenCV's stereo_calib sample: on opencv-doc's
  // pairs it gives the plausible camera (fx 535.7 px, as Tsai's and calibrateCamera's on the
  // same views), where findChessboardCornersSB's corners (lower per-view RMS) lead calibrateCamera
  // to fx 1004 px, k3 -275. SB finds boards the classic one misses (blur, uneven light): the fallback.
  if (cv::findChessboardCorners(grey, board.size, d.points_px, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) {
    cv::cornerSubPix(grey, d.points_px, {11, 11}, {-1, -1}, {cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 30, 0.01});
    d.found = true, d.method = "classic+subpix";
    return d;
  }
  d.points_px.clear();
  if (cv::findChessboardCornersSB(grey, board.size, d.points_px, cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY))
    d.found = true, d.method = "sb";
  return d;
}

ImageSet detectPatterns(const std::vector<std::string>& paths, const Board& board) {
  ImageSet set;
  for (const std::string& path : paths) {
    // Checked first: imread would also log its own warning about the missing file.
    if (!std::filesystem::is_regular_file(path)) throw CalibrationError("cannot read the image '" + path + "': no such file");
    const cv::Mat grey = cv::imread(path, cv::IMREAD_GRAYSCALE);
    if (grey.empty()) throw CalibrationError("cannot read the image '" + path + "': not an image OpenCV can decode");
    if (set.views.empty()) set.size_px = grey.size();
    if (grey.size() != set.size_px)
      throw CalibrationError("'" + path + "' is " + std::to_string(grey.cols) + "x" + std::to_string(grey.rows) + ", the first image " +
                             std::to_string(set.size_px.width) + "x" + std::to_string(set.size_px.height) + ": one camera's images share a size");
    Detection d = detectPattern(grey, board);
    d.path = path;
    set.views.push_back(std::move(d));
  }
  return set;
}

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

/// Flags the views far above the median: a wrong detection, a moved board, motion blur.
void flagOutliers(std::vector<ViewError>& views) {
  std::vector<double> rms;
  for (const ViewError& v : views) rms.push_back(v.rms_px);
  const double m = median(rms);
  for (ViewError& v : views) v.outlier = v.rms_px > kOutlierFactor * m;
}

std::string tooFew(std::size_t have, const char* what) {
  return "only " + std::to_string(have) + " usable " + what + ", at least " + std::to_string(kMinViews) + " are needed";
}

/// calibrateCamera on `views` (each found), with the per-view RMS.
CameraCalibration solveCamera(cv::Size size_px, const std::vector<const Detection*>& views, const Board& board) {
  CameraCalibration c;
  c.size_px = size_px;
  for (const Detection* d : views) c.points_px.push_back(d->points_px);
  const std::vector<std::vector<cv::Point3f>> object(views.size(), board.objectPoints());
  cv::Mat rvecs, tvecs, std_intrinsic, std_extrinsic, per_view;
  c.camera_matrix = cv::Mat::eye(3, 3, CV_64F);
  c.distortion = cv::Mat::zeros(1, 5, CV_64F);
  c.rms_px = cv::calibrateCamera(object, c.points_px, c.size_px, c.camera_matrix, c.distortion, rvecs, tvecs, std_intrinsic, std_extrinsic,
                                 per_view, 0, {cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-9});
  for (std::size_t i = 0; i < views.size(); ++i) c.views.push_back({views[i]->path, per_view.at<double>(static_cast<int>(i)), false});
  flagOutliers(c.views);
  return c;
}

}  // namespace

CameraCalibration calibrateCamera(const ImageSet& images, const Board& board) {
  std::vector<const Detection*> found;
  std::vector<std::string> rejected;
  for (const Detection& d : images.views)
    if (d.found) found.push_back(&d);
    else rejected.push_back(d.path + ": pattern not found");
  if (found.size() < static_cast<std::size_t>(kMinViews)) throw CalibrationError(tooFew(found.size(), "views"));
  CameraCalibration c = solveCamera(images.size_px, found, board);
  // Once, the views far above the median are left out and the camera solved again: such a view
  // is a misplaced corner or a moving board, and it pulls the lens towards itself. Not twice: the
  // median of what is left would eat into good views.
  std::vector<const Detection*> kept;
  std::vector<std::string> outliers;
  for (std::size_t i = 0; i < found.size(); ++i)
    if (!c.views[i].outlier) kept.push_back(found[i]);
    else outliers.push_back(found[i]->path + ": outlier, RMS " + cv::format("%.3f", c.views[i].rms_px) + " px > " +
                            cv::format("%.0f", kOutlierFactor) + " x the median");
  if (!outliers.empty() && kept.size() >= static_cast<std::size_t>(kMinViews)) {
    c = solveCamera(images.size_px, kept, board);
    rejected.insert(rejected.end(), outliers.begin(), outliers.end());
  }
  c.rejected = rejected;
  c.coverage = coverageFraction(c.size_px, c.points_px);
  return c;
}

namespace {

struct Pairs {
  std::vector<std::vector<cv::Point3f>> object;
  std::vector<std::vector<cv::Point2f>> points[2];
  std::vector<std::string> paths;
};

/// A grid of W×H with W != H is found in one of two orders, one the reverse of the other (the
/// board turned 180°); each is a valid view alone, but a pair must number its points alike.
/// The cameras of a rig look roughly the same way, so the right's first-to-last diagonal points
/// the left's way once aligned.
std::vector<cv::Point2f> alignedTo(const std::vector<cv::Point2f>& left, std::vector<cv::Point2f> right) {
  const cv::Point2f dl = left.back() - left.front(), dr = right.back() - right.front();
  if (dl.dot(dr) < 0) std::reverse(right.begin(), right.end());
  return right;
}

bool kept(const CameraCalibration& c, const std::string& path) {
  return std::any_of(c.views.begin(), c.views.end(), [&](const ViewError& v) { return v.path == path; });
}

/// The pairs both cameras' own calibrations kept (pattern found, not an outlier).
Pairs usablePairs(const ImageSet& left, const ImageSet& right, const CameraCalibration (&camera)[2], const Board& board,
                  std::vector<std::string>& rejected) {
  Pairs p;
  for (std::size_t i = 0; i < left.views.size(); ++i) {
    const Detection& l = left.views[i];
    const Detection& r = right.views[i];
    const bool in_left = kept(camera[0], l.path), in_right = kept(camera[1], r.path);
    if (!in_left || !in_right) {
      rejected.push_back(l.path + " / " + r.path + ": not used by " + (!in_left && !in_right ? "either camera" : !in_left ? "the left camera" : "the right camera"));
      continue;
    }
    p.object.push_back(board.objectPoints());
    p.points[0].push_back(l.points_px);
    p.points[1].push_back(alignedTo(l.points_px, r.points_px));
    p.paths.push_back(l.path);
  }
  return p;
}

}  // namespace

StereoCalibration calibrateStereo(const ImageSet& left, const ImageSet& right, const Board& board) {
  if (left.views.size() != right.views.size())
    throw CalibrationError(std::to_string(left.views.size()) + " left images but " + std::to_string(right.views.size()) +
                           " right ones: they are pairs, in the same order");
  StereoCalibration s;
  // Each camera alone first, on all of its own views: the joint solve's starting point.
  s.camera[0] = calibrateCamera(left, board);
  s.camera[1] = calibrateCamera(right, board);
  const Pairs p = usablePairs(left, right, s.camera, board, s.rejected);
  if (p.paths.size() < static_cast<std::size_t>(kMinViews)) throw CalibrationError(tooFew(p.paths.size(), "pairs"));
  cv::Mat E, F, per_view;
  // Joint refinement of both cameras and their relative pose from there: on opencv-doc's pairs
  // its stereo RMS is 0.2956 px against 0.3016 px with the intrinsics fixed (CALIB_FIX_INTRINSIC).
  s.rms_px = cv::stereoCalibrate(p.object, p.points[0], p.points[1], s.camera[0].camera_matrix, s.camera[0].distortion,
                                 s.camera[1].camera_matrix, s.camera[1].distortion, left.size_px, s.R, s.T, E, F, per_view,
                                 cv::CALIB_USE_INTRINSIC_GUESS, {cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-9});
  for (int i = 0; i < per_view.rows; ++i) {
    const double l = per_view.at<double>(i, 0), r = per_view.at<double>(i, 1);
    s.pairs.push_back({p.paths[static_cast<std::size_t>(i)], std::sqrt((l * l + r * r) / 2), false});
  }
  flagOutliers(s.pairs);
  s.baseline_m = cv::norm(s.T);
  return s;
}

namespace {

std::vector<cv::Point> hullOf(const std::vector<cv::Point2f>& points_px) {
  std::vector<cv::Point> pts, hull;
  for (const cv::Point2f& p : points_px) pts.emplace_back(cvRound(p.x), cvRound(p.y));
  cv::convexHull(pts, hull);
  return hull;
}

cv::Scalar viewColour(std::size_t i, std::size_t n) {
  // Hues spread round the circle, one per view, at full saturation: neighbouring views stay apart.
  cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(static_cast<double>(180 * i / std::max<std::size_t>(n, 1)), 255, 255)), bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  const cv::Vec3b c = bgr.at<cv::Vec3b>(0, 0);
  return {static_cast<double>(c[0]), static_cast<double>(c[1]), static_cast<double>(c[2])};
}

}  // namespace

cv::Mat coveragePicture(cv::Size size_px, const std::vector<std::vector<cv::Point2f>>& views) {
  // Black where no view reaches (the unconstrained part), dark grey inside the union of the hulls.
  cv::Mat picture(size_px, CV_8UC3, cv::Scalar::all(0));
  for (const auto& v : views) cv::fillConvexPoly(picture, hullOf(v), cv::Scalar::all(48));
  for (std::size_t i = 0; i < views.size(); ++i) {
    const cv::Scalar colour = viewColour(i, views.size());
    cv::polylines(picture, hullOf(views[i]), true, colour, 1, cv::LINE_AA);
    for (const cv::Point2f& p : views[i]) cv::circle(picture, {cvRound(p.x), cvRound(p.y)}, 2, colour, cv::FILLED, cv::LINE_AA);
  }
  cv::rectangle(picture, {0, 0}, {size_px.width - 1, size_px.height - 1}, cv::Scalar::all(255));  // the image's edge
  return picture;
}

double coverageFraction(cv::Size size_px, const std::vector<std::vector<cv::Point2f>>& views) {
  // Rasterised: the union of convex polygons has no closed form worth its code.
  cv::Mat mask = cv::Mat::zeros(size_px, CV_8U);
  for (const auto& v : views) cv::fillConvexPoly(mask, hullOf(v), 255);
  return static_cast<double>(cv::countNonZero(mask)) / static_cast<double>(size_px.area());
}

void writeCoveragePicture(const std::string& path, const CameraCalibration& camera) {
  if (!cv::imwrite(path, coveragePicture(camera.size_px, camera.points_px))) throw CalibrationError("cannot write '" + path + "'");
}

TsaiIntrinsics toIntrinsics(const CameraCalibration& camera, double pitch_m) {
  const cv::Mat& D = camera.distortion;
  return geometry::intrinsicsFromOpenCv(cv::Matx33d(camera.camera_matrix), std::vector<double>(D.begin<double>(), D.end<double>()),
                                        camera.size_px.width, camera.size_px.height, pitch_m, "the calibration");
}

StereoRig toRig(const StereoCalibration& stereo, double pitch_m) {
  StereoRig rig;
  rig.camera[0] = CameraModel(toIntrinsics(stereo.camera[0], pitch_m), CameraPose{});
  rig.camera[1] = CameraModel(toIntrinsics(stereo.camera[1], pitch_m),
                              geometry::poseFromOpenCv(cv::Matx33d(stereo.R), cv::Vec3d(stereo.T), "stereoCalibrate's R"));
  return rig;
}

std::string cameraFileYaml(const CameraCalibration& camera, double pitch_m) {
  const TsaiIntrinsics k = toIntrinsics(camera, pitch_m);
  const OpenCvDistortion& d = k.opencv;
  const cv::Mat& K = camera.camera_matrix;
  std::ostringstream o;
  o << std::setprecision(17);
  o << "# rhecs single-camera calibration (rhecs calibrate camera): the keys of a rig file's camera,\n"
    << "# without a pose; pitch_m is nominal (--pitch-um), only focal_m / pitch_m is measured.\n"
    << "camera:\n"
    << "  focal_m: " << k.focal_m << "\n  scale_x: " << k.scale_x << "\n"
    << "  pitch_m: [" << k.pitch_x_m << ", " << k.pitch_y_m << "]\n"
    << "  centre_px: [" << k.centre_x_px << ", " << k.centre_y_px << "]\n"
    << "  lens: opencv\n  distortion: [" << d.k1 << ", " << d.k2 << ", " << d.p1 << ", " << d.p2 << ", " << d.k3 << "]\n"
    << "  size_px: [" << k.width_px << ", " << k.height_px << "]\n"
    << "# The same in OpenCV's terms\n"
    << "camera_matrix: [" << K.at<double>(0, 0) << ", 0, " << K.at<double>(0, 2) << ", 0, " << K.at<double>(1, 1) << ", "
    << K.at<double>(1, 2) << ", 0, 0, 1]\n"
    << "distortion_coefficients: [" << d.k1 << ", " << d.k2 << ", " << d.p1 << ", " << d.p2 << ", " << d.k3 << "]\n"
    << "rms_px: " << camera.rms_px << "\nviews: " << camera.views.size() << "\ncoverage: " << camera.coverage << "\n";
  return o.str();
}

void saveCameraFile(const std::string& path, const CameraCalibration& camera, double pitch_m) {
  writeFileAtomically(path, cameraFileYaml(camera, pitch_m));
}

std::string coveragePath(const std::string& output, const std::string& tag) {
  std::filesystem::path p(output);
  const std::string stem = p.has_extension() ? p.stem().string() : p.filename().string();
  return (p.parent_path() / (stem + (tag.empty() ? "" : "." + tag) + ".coverage.png")).string();
}

}  // namespace rhecs::calib
