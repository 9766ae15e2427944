#include "rhecs/domain/stereo_rig.hpp"

#include <yaml-cpp/yaml.h>

#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include "rhecs/text_file.hpp"
#include "yaml_errors.hpp"

namespace rhecs {

std::optional<Eigen::Vector4d> StereoRig::observe(const Eigen::Vector3d& world) const {
  auto a = camera[0].projectPoint(world), b = camera[1].projectPoint(world);
  if (!a || !b) return std::nullopt;
  return Eigen::Vector4d(a->x(), a->y(), b->x(), b->y());
}

Eigen::Matrix<double, 4, 3> StereoRig::jacobian(const Eigen::Vector3d& world) const {
  Eigen::Matrix<double, 4, 3> J;
  J.topRows<2>() = camera[0].imageJacobian(world);
  J.bottomRows<2>() = camera[1].imageJacobian(world);
  return J;
}

namespace {

struct Reader {
  std::string file;
  [[noreturn]] void fail(const YAML::Node& n, const std::string& key, const std::string& what) const {
    detail::failAt(file, n, key, what);
  }
  YAML::Node child(const YAML::Node& parent, const std::string& key, const std::string& path) const {
    YAML::Node n = parent[key];
    if (!n) fail(parent, path + key, "missing");
    return n;
  }
  double number(const YAML::Node& parent, const std::string& key, const std::string& path) const {
    return detail::readNumber(file, child(parent, key, path), path + key);
  }
  template <int N>
  Eigen::Matrix<double, N, 1> vec(const YAML::Node& parent, const std::string& key, const std::string& path) const {
    return detail::readVector<N>(file, child(parent, key, path), path + key);
  }
};

}  // namespace

StereoRig stereoRigFromYaml(const std::string& text, const std::string& display_name) {
  Reader r{display_name};
  const YAML::Node root = detail::parseYaml(text, display_name);
  if (!root.IsMap()) throw std::runtime_error(display_name + ": a calibration file is a map with 'cameras:'");
  YAML::Node cams = r.child(root, "cameras", "");
  if (!cams.IsSequence() || cams.size() != 2) r.fail(cams, "cameras", "expected a list of exactly 2 cameras");
  StereoRig rig;
  for (int i = 0; i < 2; ++i) {
    const YAML::Node c = cams[i];
    const std::string path = "cameras[" + std::to_string(i) + "].";
    TsaiIntrinsics k;
    k.focal_m = r.number(c, "focal_m", path);
    k.scale_x = r.number(c, "scale_x", path);
    Eigen::Vector2d pitch = r.vec<2>(c, "pitch_m", path), centre = r.vec<2>(c, "centre_px", path),
                    size = r.vec<2>(c, "size_px", path);
    k.pitch_x_m = pitch.x();
    k.pitch_y_m = pitch.y();
    k.centre_x_px = centre.x();
    k.centre_y_px = centre.y();
    k.kappa_per_m2 = r.number(c, "kappa_per_m2", path);
    k.width_px = static_cast<int>(size.x());
    k.height_px = static_cast<int>(size.y());
    if (k.focal_m <= 0) r.fail(c["focal_m"], path + "focal_m", "must be > 0");
    if (k.scale_x <= 0 || k.pitch_x_m <= 0 || k.pitch_y_m <= 0) r.fail(c, path + "scale_x/pitch_m", "must be > 0");
    if (k.width_px <= 0 || k.height_px <= 0) r.fail(c["size_px"], path + "size_px", "must be positive");
    Eigen::Vector3d angles = r.vec<3>(c, "rotation_xyz_rad", path);
    CameraPose pose;
    pose.R = paperRotation(angles.x(), angles.y(), angles.z());
    pose.T = r.vec<3>(c, "translation_m", path);
    rig.camera[i] = CameraModel(k, pose);
  }
  return rig;
}

StereoRig loadStereoRig(const std::string& path) {
  const TextFile file = readTextFile(path);
  if (!file.ok()) throw std::runtime_error(path + ": cannot load the calibration file: " + file.error);
  return stereoRigFromYaml(file.text, path);
}

std::string stereoRigToYaml(const StereoRig& rig) {
  std::ostringstream o;
  o << std::setprecision(17);
  o << "# rhecs stereo rig calibration (Tsai model; see core/include/rhecs/domain/stereo_rig.hpp)\ncameras:\n";
  const char* names[2] = {"left", "right"};
  for (int i = 0; i < 2; ++i) {
    const TsaiIntrinsics& k = rig.camera[i].intrinsics();
    const CameraPose& p = rig.camera[i].pose();
    const Eigen::Vector3d a = paperAngles(p.R);
    o << "  - name: " << names[i] << "\n"
      << "    focal_m: " << k.focal_m << "\n"
      << "    scale_x: " << k.scale_x << "\n"
      << "    pitch_m: [" << k.pitch_x_m << ", " << k.pitch_y_m << "]\n"
      << "    centre_px: [" << k.centre_x_px << ", " << k.centre_y_px << "]\n"
      << "    kappa_per_m2: " << k.kappa_per_m2 << "\n"
      << "    size_px: [" << k.width_px << ", " << k.height_px << "]\n"
      << "    rotation_xyz_rad: [" << a.x() << ", " << a.y() << ", " << a.z() << "]\n"
      << "    translation_m: [" << p.T.x() << ", " << p.T.y() << ", " << p.T.z() << "]\n";
  }
  return o.str();
}

void saveStereoRig(const StereoRig& rig, const std::string& path) {
  std::ofstream out(path);
  out << stereoRigToYaml(rig);
  if (!out) throw std::runtime_error(path + ": cannot write the calibration file");
}

}  // namespace rhecs

namespace rhecs {

TsaiIntrinsics DefaultRig::intrinsics() {
  TsaiIntrinsics k;
  k.kappa_per_m2 = 1200.0;  // about 1 % radial shift at the image corners
  return k;
}

PanTiltHead DefaultRig::head(int camera) {
  const double y = camera == 0 ? -0.15 : 0.15;
  return PanTiltHead::facing({workspaceCentre().x() + 0.90, y, 0.30}, workspaceCentre());
}

StereoRig DefaultRig::rig() {
  StereoRig r;
  for (int i = 0; i < 2; ++i) r.camera[i] = CameraModel(intrinsics(), head(i).cameraPose(0, 0));
  return r;
}

}  // namespace rhecs
