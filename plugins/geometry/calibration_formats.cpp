#include "calibration_formats.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/persistence.hpp>
#include <sstream>
#include <stdexcept>

#include "rhecs/engine/log.hpp"
#include "rhecs/engine/output_file.hpp"
#include "rhecs/text_file.hpp"
#include "rhecs/yaml_document.hpp"

namespace rhecs::geometry {

namespace fs = std::filesystem;

namespace {

/// x_c2 = R x_c1 + T: the right camera's pose in the left camera's frame, OpenCV's (and the
/// stereo_calib sample's) convention.
struct RelativePose {
  cv::Matx33d R = cv::Matx33d::eye();
  cv::Vec3d T;
};

/// One camera as OpenCV writes it.
struct OpenCvCamera {
  cv::Matx33d K;
  std::vector<double> D;  ///< k1 k2 p1 p2 k3
  int width_px = 0, height_px = 0;
};

/// Both cameras and what stereoRectify makes of them (the sample's extrinsics.yml; ROS's
/// rectification_matrix and projection_matrix).
struct OpenCvPair {
  OpenCvCamera camera[2];
  RelativePose pose;
  cv::Mat R1, R2, P1, P2, Q;
};

cv::Matx33d cameraMatrix(const TsaiIntrinsics& k) {
  return {k.focalX_px(), 0, k.centre_x_px, 0, k.focalY_px(), k.centre_y_px, 0, 0, 1};
}

/// The rig of two OpenCV cameras, the world at the left one (R = I, T = 0).
StereoRig rigOf(const OpenCvPair& p, double pitch_m, const std::string& where) {
  StereoRig rig;
  for (int i = 0; i < 2; ++i) {
    const OpenCvCamera& c = p.camera[i];
    const std::string camera = where + (i == 0 ? " (camera 1)" : " (camera 2)");
    rig.camera[i] = CameraModel(intrinsicsFromOpenCv(c.K, c.D, c.width_px, c.height_px, pitch_m, camera),
                                i == 0 ? CameraPose{} : poseFromOpenCv(p.pose.R, p.pose.T, where));
  }
  return rig;
}

/// OpenCV's description of a rig (its world moved to the left camera), rectified.
OpenCvPair pairOf(const StereoRig& rig_in) {
  const StereoRig rig = relativeToLeft(rig_in);
  OpenCvPair p;
  for (int i = 0; i < 2; ++i) {
    const OpenCvDistortion d = openCvCoefficients(rig.camera[i]);
    const TsaiIntrinsics& k = rig.camera[i].intrinsics();
    p.camera[i] = {cameraMatrix(k), {d.k1, d.k2, d.p1, d.p2, d.k3}, k.width_px, k.height_px};
  }
  const CameraPose& right = rig.camera[1].pose();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) p.pose.R(r, c) = right.R(c, r);
    p.pose.T[r] = right.T[r];
  }
  cv::stereoRectify(p.camera[0].K, p.camera[0].D, p.camera[1].K, p.camera[1].D,
                    cv::Size(p.camera[0].width_px, p.camera[0].height_px), p.pose.R, p.pose.T, p.R1, p.R2, p.P1, p.P2, p.Q,
                    cv::CALIB_ZERO_DISPARITY, 0);
  return p;
}

// ---- OpenCV's stereo_calib files ---------------------------------------------------------

cv::Mat readMat(const cv::FileStorage& fs, const std::string& key, const std::string& file) {
  cv::Mat m;
  fs[key] >> m;
  if (m.empty()) throw std::runtime_error(file + ": no matrix '" + key + "'");
  m.convertTo(m, CV_64F);
  return m;
}

OpenCvPair readOpenCv(const std::string& dir, const ForeignOptions& o) {
  const std::string in = (fs::path(dir) / "intrinsics.yml").string(), ex = (fs::path(dir) / "extrinsics.yml").string();
  OpenCvPair p;
  try {
    cv::FileStorage fi(in, cv::FileStorage::READ), fe(ex, cv::FileStorage::READ);
    if (!fi.isOpened()) throw std::runtime_error(in + ": cannot open it");
    if (!fe.isOpened()) throw std::runtime_error(ex + ": cannot open it");
    // The sample writes no image size; rhecs writes it beside the sample's keys.
    int w = o.width_px, h = o.height_px;
    if (!fi["image_width"].empty()) fi["image_width"] >> w;
    if (!fi["image_height"].empty()) fi["image_height"] >> h;
    if (w <= 0 || h <= 0) throw std::runtime_error(in + ": holds no image size (image_width, image_height): give it (--size WxH)");
    for (int i = 0; i < 2; ++i) {
      const std::string n = std::to_string(i + 1);
      const cv::Mat K = readMat(fi, "M" + n, in), D = readMat(fi, "D" + n, in);
      if (K.rows != 3 || K.cols != 3) throw std::runtime_error(in + ": M" + n + " is not 3×3");
      p.camera[i] = {cv::Matx33d(K), std::vector<double>(D.begin<double>(), D.end<double>()), w, h};
    }
    const cv::Mat R = readMat(fe, "R", ex), T = readMat(fe, "T", ex);
    if (R.rows != 3 || R.cols != 3 || T.total() != 3) throw std::runtime_error(ex + ": R must be 3×3 and T 3×1");
    p.pose = {cv::Matx33d(R), cv::Vec3d(T.at<double>(0), T.at<double>(1), T.at<double>(2))};
  } catch (const cv::Exception& e) {
    throw std::runtime_error(dir + ": not OpenCV calibration files: " + e.err);
  }
  return p;
}

void writeOpenCv(const OpenCvPair& p, const std::string& dir) {
  // FileStorage writes to memory; the bytes then go whole or not at all.
  cv::FileStorage fi(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  fi << "M1" << cv::Mat(p.camera[0].K) << "D1" << cv::Mat(p.camera[0].D) << "M2" << cv::Mat(p.camera[1].K) << "D2"
     << cv::Mat(p.camera[1].D) << "image_width" << p.camera[0].width_px << "image_height" << p.camera[0].height_px;
  writeFileAtomically((fs::path(dir) / "intrinsics.yml").string(), fi.releaseAndGetString());
  cv::FileStorage fe(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  fe << "R" << cv::Mat(p.pose.R) << "T" << cv::Mat(p.pose.T) << "R1" << p.R1 << "R2" << p.R2 << "P1" << p.P1 << "P2" << p.P2
     << "Q" << p.Q;
  writeFileAtomically((fs::path(dir) / "extrinsics.yml").string(), fe.releaseAndGetString());
}

// ---- ROS camera_info ---------------------------------------------------------------------

[[noreturn]] void failAt(const std::string& file, const YAML::Node& n, const std::string& key, const std::string& what) {
  const YAML::Mark m = n.Mark();
  std::string where = file;
  if (m.line >= 0) where.append(":").append(std::to_string(m.line + 1)).append(":").append(std::to_string(m.column + 1));
  throw std::runtime_error(where + ": " + key + ": " + what);
}

/// A camera_info matrix {rows, cols, data}: its data, rows × cols of them.
std::vector<double> rosMatrix(const YAML::Node& root, const std::string& key, int rows, int cols, const std::string& file) {
  const YAML::Node m = root[key];
  if (!m) failAt(file, root, key, "missing");
  const YAML::Node data = m["data"];
  if (!m.IsMap() || !data || !data.IsSequence()) failAt(file, m, key, "expected { rows, cols, data: [...] }");
  if (m["rows"].as<int>(-1) != rows || m["cols"].as<int>(-1) != cols || data.size() != static_cast<std::size_t>(rows * cols))
    failAt(file, m, key, "expected " + std::to_string(rows) + "×" + std::to_string(cols) + " values");
  std::vector<double> v;
  for (const YAML::Node& x : data) {
    try {
      v.push_back(x.as<double>());
    } catch (const YAML::Exception&) {
      failAt(file, x, key + ".data", "expected a number");
    }
  }
  return v;
}

struct RosCamera {
  OpenCvCamera camera;
  cv::Matx33d rectification = cv::Matx33d::eye();
  cv::Matx34d projection;
};

RosCamera readRosCamera(const std::string& file) {
  const TextFile text = readTextFile(file);
  if (!text.ok()) throw std::runtime_error(file + ": cannot read it: " + text.error);
  YAML::Node root;
  try {
    root = loadYamlDocument(text.text).root;
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(file + ":" + std::to_string(e.mark.line + 1) + ":" + std::to_string(e.mark.column + 1) + ": malformed YAML: " + e.msg);
  }
  if (!root.IsMap()) throw std::runtime_error(file + ": a camera_info file is a map (image_width, camera_matrix, ...)");
  RosCamera c;
  for (const char* key : {"image_width", "image_height"})
    if (!root[key] || root[key].as<int>(0) <= 0) failAt(file, root[key] ? root[key] : root, key, "expected a positive integer");
  c.camera.width_px = root["image_width"].as<int>(), c.camera.height_px = root["image_height"].as<int>();
  const std::string model = root["distortion_model"] ? root["distortion_model"].as<std::string>("") : "";
  if (model != "plumb_bob" && model != "rational_polynomial")
    failAt(file, root["distortion_model"] ? root["distortion_model"] : root, "distortion_model",
           "'" + model + "': rhecs reads plumb_bob (k1 k2 p1 p2 k3), and rational_polynomial with its k4–k6 zero");
  const std::vector<double> K = rosMatrix(root, "camera_matrix", 3, 3, file);
  c.camera.K = cv::Matx33d(K.data());
  const YAML::Node d = root["distortion_coefficients"];
  const int n = d && d["cols"] ? d["cols"].as<int>(0) : 0;
  c.camera.D = rosMatrix(root, "distortion_coefficients", 1, n, file);
  c.rectification = cv::Matx33d(rosMatrix(root, "rectification_matrix", 3, 3, file).data());
  c.projection = cv::Matx34d(rosMatrix(root, "projection_matrix", 3, 4, file).data());
  return c;
}

/// The pair from ROS's two files: each camera rectified by its R_i (x_rect = R_i x_c), the right
/// rectified frame the left one shifted by P2's translation column: x_rect2 = x_rect1 + t with
/// t = (P2[0][3] / P2[0][0], P2[1][3] / P2[1][1], 0). So x_c2 = R2ᵀ R1 x_c1 + R2ᵀ t.
OpenCvPair readRos(const std::string& dir) {
  const RosCamera left = readRosCamera((fs::path(dir) / "left.yaml").string());
  const RosCamera right = readRosCamera((fs::path(dir) / "right.yaml").string());
  OpenCvPair p;
  p.camera[0] = left.camera, p.camera[1] = right.camera;
  const cv::Vec3d t(right.projection(0, 3) / right.projection(0, 0), right.projection(1, 3) / right.projection(1, 1), 0);
  p.pose.R = right.rectification.t() * left.rectification;
  p.pose.T = right.rectification.t() * t;
  return p;
}

std::string rosMatrixYaml(const char* key, int rows, int cols, const double* data) {
  YAML::Emitter e;
  e << YAML::BeginMap << YAML::Key << key << YAML::Value << YAML::BeginMap << YAML::Key << "rows" << YAML::Value << rows
    << YAML::Key << "cols" << YAML::Value << cols << YAML::Key << "data" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (int i = 0; i < rows * cols; ++i) e << data[i];
  e << YAML::EndSeq << YAML::EndMap << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

void writeRos(const OpenCvPair& p, const std::string& dir) {
  for (int i = 0; i < 2; ++i) {
    const OpenCvCamera& c = p.camera[i];
    const cv::Mat R = i == 0 ? p.R1 : p.R2, P = i == 0 ? p.P1 : p.P2;
    std::ostringstream o;
    o.precision(17);
    o << "image_width: " << c.width_px << "\nimage_height: " << c.height_px << "\ncamera_name: " << (i == 0 ? "left" : "right")
      << "\n" << rosMatrixYaml("camera_matrix", 3, 3, c.K.val) << "distortion_model: plumb_bob\n"
      << rosMatrixYaml("distortion_coefficients", 1, 5, c.D.data()) << rosMatrixYaml("rectification_matrix", 3, 3, R.ptr<double>())
      << rosMatrixYaml("projection_matrix", 3, 4, P.ptr<double>());
    writeFileAtomically((fs::path(dir) / (i == 0 ? "left.yaml" : "right.yaml")).string(), o.str());
  }
}

}  // namespace

CalibrationFormat calibrationFormatNamed(const std::string& name) {
  if (name == "rhecs") return CalibrationFormat::Rhecs;
  if (name == "opencv") return CalibrationFormat::OpenCv;
  if (name == "ros") return CalibrationFormat::Ros;
  throw std::invalid_argument("'" + name + "' is not a calibration format: rhecs, opencv (intrinsics.yml + extrinsics.yml) or ros (left.yaml + right.yaml)");
}

CalibrationFormat detectCalibrationFormat(const std::string& path) {
  if (fs::is_directory(path)) {
    if (fs::exists(fs::path(path) / "intrinsics.yml")) return CalibrationFormat::OpenCv;
    if (fs::exists(fs::path(path) / "left.yaml")) return CalibrationFormat::Ros;
    throw std::runtime_error(path + ": a folder with neither intrinsics.yml (OpenCV's stereo_calib) nor left.yaml (ROS camera_info)");
  }
  return CalibrationFormat::Rhecs;
}

StereoRig readCalibration(const std::string& path, const ForeignOptions& options) {
  switch (detectCalibrationFormat(path)) {
    case CalibrationFormat::OpenCv: return rigOf(readOpenCv(path, options), options.pitch_m, path);
    case CalibrationFormat::Ros: return rigOf(readRos(path), options.pitch_m, path);
    case CalibrationFormat::Rhecs: break;
  }
  return loadStereoRig(path);
}

std::vector<std::string> writeCalibration(const StereoRig& rig, CalibrationFormat format, const std::string& path) {
  std::vector<std::string> notes;
  if (format == CalibrationFormat::Rhecs) {
    saveStereoRig(rig, path);
    return notes;
  }
  for (int i = 0; i < 2; ++i) {
    double deviation_px = 0;
    openCvCoefficients(rig.camera[i], &deviation_px);
    if (rig.camera[i].intrinsics().lens == LensModel::Tsai)
      notes.push_back("camera " + std::to_string(i + 1) + ": Tsai's q written as OpenCV's series k1 k2 k3; within " +
                      formatted("%.2g", deviation_px) + " px of Tsai's model over the image");
  }
  notes.push_back("the world frame is the left camera's (OpenCV's and ROS's files hold no other)");
  fs::create_directories(path);
  if (format == CalibrationFormat::OpenCv) writeOpenCv(pairOf(rig), path);
  else writeRos(pairOf(rig), path);
  return notes;
}

StereoRig relativeToLeft(const StereoRig& rig) {
  // x_w = R1 (x_c1 − T1): a point's left-camera coordinates are the new world's.
  const CameraPose left = rig.camera[0].pose();
  StereoRig out = rig;
  for (int i = 0; i < 2; ++i) {
    const CameraPose& p = rig.camera[i].pose();
    CameraPose q;
    q.R = left.R.transpose() * p.R;  // x_c = Rᵀ R1 x_new + (T − Rᵀ R1 T1)
    q.T = p.T - q.R.transpose() * left.T;
    out.camera[i].setPose(q);
  }
  return out;
}

OpenCvDistortion openCvCoefficients(const CameraModel& camera, double* deviation_px) {
  const TsaiIntrinsics& k = camera.intrinsics();
  if (deviation_px) *deviation_px = 0;
  if (k.lens == LensModel::OpenCv) return k.opencv;
  // Tsai's Xu = Xd (1 + q ρ²) inverted as a series: ρd = ρu (1 − q ρu² + 3 q² ρu⁴ − 12 q³ ρu⁶ ...),
  // on normalised coordinates (ρu = f r): k1 = −q f², k2 = 3 q² f⁴, k3 = −12 q³ f⁶.
  const double q = k.kappa_per_m2, f2 = k.focal_m * k.focal_m;
  const OpenCvDistortion d{-q * f2, 3 * q * q * f2 * f2, 0, 0, -12 * q * q * q * f2 * f2 * f2};
  if (deviation_px) {
    TsaiIntrinsics series = k;
    series.lens = LensModel::OpenCv, series.opencv = d;
    const CameraModel other(series, camera.pose());
    for (int v = 0; v <= k.height_px; v += 8)
      for (int u = 0; u <= k.width_px; u += 8) {
        const auto xu = camera.undistortPixel({u, v});
        const auto xd = xu ? other.distort(*xu) : std::nullopt;
        *deviation_px = std::max(*deviation_px, xd ? (other.sensorToPixel(*xd) - Eigen::Vector2d(u, v)).norm() : INFINITY);
      }
  }
  return d;
}

TsaiIntrinsics intrinsicsFromOpenCv(const cv::Matx33d& K, const std::vector<double>& D, int width_px, int height_px,
                                    double pitch_m, const std::string& where) {
  if (!(K(0, 0) > 0) || !(K(1, 1) > 0) || K(2, 0) != 0 || K(2, 1) != 0 || K(2, 2) != 1)
    throw std::runtime_error(where + ": not a camera matrix [fx 0 cx; 0 fy cy; 0 0 1]");
  if (K(0, 1) != 0) throw std::runtime_error(where + ": a skewed camera matrix (K[0][1] ≠ 0): rhecs's cameras have none");
  const std::size_t n = D.size();
  if (n != 4 && n != 5 && n != 8 && n != 12 && n != 14)
    throw std::runtime_error(where + ": " + std::to_string(n) + " distortion coefficients: OpenCV's are 4, 5, 8, 12 or 14");
  for (std::size_t i = 5; i < n; ++i)
    if (D[i] != 0)
      throw std::runtime_error(where + ": distortion coefficient " + std::to_string(i + 1) +
                               " ≠ 0: the rational, thin-prism and tilt terms are not rhecs's (k1 k2 p1 p2 k3 only)");
  if (width_px <= 0 || height_px <= 0) throw std::runtime_error(where + ": no image size");
  TsaiIntrinsics k;
  k.lens = LensModel::OpenCv, k.kappa_per_m2 = 0;
  k.opencv = {D[0], D[1], D[2], D[3], n > 4 ? D[4] : 0.0};
  k.pitch_x_m = k.pitch_y_m = pitch_m;
  k.focal_m = K(1, 1) * pitch_m;
  k.scale_x = K(0, 0) / K(1, 1);
  k.centre_x_px = K(0, 2), k.centre_y_px = K(1, 2);
  k.width_px = width_px, k.height_px = height_px;
  return k;
}

CameraPose poseFromOpenCv(const cv::Matx33d& R, const cv::Vec3d& T, const std::string& where) {
  CameraPose pose;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) pose.R(r, c) = R(c, r);
    pose.T[r] = T[r];
  }
  if (std::abs(pose.R.determinant() - 1) > 1e-6 || !(pose.R * pose.R.transpose()).isIdentity(1e-6))
    throw std::runtime_error(where + ": R is not a rotation");
  return pose;
}

}  // namespace rhecs::geometry
