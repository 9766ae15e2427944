#include "rhecs/domain/stereo_rig.hpp"

#include <yaml-cpp/yaml.h>

#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include "rhecs/engine/output_file.hpp"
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

/// The lens: `lens: tsai` (the default, for files older than the key) with `kappa_per_m2`, or
/// `lens: opencv` with `distortion: [k1, k2, p1, p2, k3]`; one or the other, never both.
void readLens(const Reader& r, const YAML::Node& c, const std::string& path, TsaiIntrinsics& k) {
  if (c["lens"] && !c["lens"].IsScalar()) r.fail(c["lens"], path + "lens", "expected tsai or opencv");
  const std::string lens = c["lens"] ? c["lens"].Scalar() : std::string("tsai");
  if (lens == "tsai") {
    if (c["distortion"]) r.fail(c["distortion"], path + "distortion", "is OpenCV's; a 'lens: tsai' camera has kappa_per_m2 only");
    k.lens = LensModel::Tsai;
    k.kappa_per_m2 = r.number(c, "kappa_per_m2", path);
  } else if (lens == "opencv") {
    if (c["kappa_per_m2"]) r.fail(c["kappa_per_m2"], path + "kappa_per_m2", "is Tsai's; a 'lens: opencv' camera has distortion only");
    const YAML::Node d = r.child(c, "distortion", path);
    if (!d.IsSequence() || (d.size() != 4 && d.size() != 5))
      r.fail(d, path + "distortion", "expected [k1, k2, p1, p2] or [k1, k2, p1, p2, k3]");
    double v[5] = {0, 0, 0, 0, 0};
    for (std::size_t j = 0; j < d.size(); ++j) v[j] = detail::readNumber(r.file, d[j], path + "distortion");
    k.lens = LensModel::OpenCv;
    k.opencv = {v[0], v[1], v[2], v[3], v[4]};
  } else {
    r.fail(c["lens"], path + "lens", "'" + lens + "' is not a lens model: tsai or opencv");
  }
}

/// Where an OpenCV lens folds over within the image, undistortion has no unique answer there:
/// a calibration extrapolated past its views. Checked along the border (the polynomial's worst).
void checkInvertible(const Reader& r, const YAML::Node& c, const std::string& path, const CameraModel& cam) {
  const TsaiIntrinsics& k = cam.intrinsics();
  if (k.lens != LensModel::OpenCv) return;
  for (int i = 0; i <= 64; ++i)
    for (const Eigen::Vector2d& px : {Eigen::Vector2d(k.width_px * i / 64.0, 0), Eigen::Vector2d(k.width_px * i / 64.0, k.height_px),
                                     Eigen::Vector2d(0, k.height_px * i / 64.0), Eigen::Vector2d(k.width_px, k.height_px * i / 64.0)}) {
      const auto u = cam.undistortPixel(px);
      const auto back = u ? cam.distort(*u) : std::nullopt;
      if (!back || (cam.sensorToPixel(*back) - px).norm() > 1e-6)
        r.fail(c["distortion"], path + "distortion",
               "does not invert at pixel (" + std::to_string(px.x()) + ", " + std::to_string(px.y()) +
                   "): the lens polynomial folds over within the image");
    }
}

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
    readLens(r, c, path, k);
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
    checkInvertible(r, c, path, rig.camera[i]);
  }
  return rig;
}

StereoRig loadStereoRig(const std::string& path) {
  const TextFile file = readTextFile(path);
  if (!file.ok()) throw std::runtime_error(path + ": cannot load the calibration file: " + file.error);
  return stereoRigFromYaml(file.text, path);
}

namespace {
std::string lensYaml(const TsaiIntrinsics& k) {
  std::ostringstream o;
  o << std::setprecision(17);
  if (k.lens == LensModel::Tsai) {
    o << "    lens: tsai\n    kappa_per_m2: " << k.kappa_per_m2 << "\n";
  } else {
    const OpenCvDistortion& d = k.opencv;
    o << "    lens: opencv\n    distortion: [" << d.k1 << ", " << d.k2 << ", " << d.p1 << ", " << d.p2 << ", " << d.k3 << "]\n";
  }
  return o.str();
}
}  // namespace

std::string stereoRigToYaml(const StereoRig& rig) {
  std::ostringstream o;
  o << std::setprecision(17);
  o << "# rhecs stereo rig calibration (see core/include/rhecs/domain/stereo_rig.hpp)\ncameras:\n";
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
      << lensYaml(k)
      << "    size_px: [" << k.width_px << ", " << k.height_px << "]\n"
      << "    rotation_xyz_rad: [" << a.x() << ", " << a.y() << ", " << a.z() << "]\n"
      << "    translation_m: [" << p.T.x() << ", " << p.T.y() << ", " << p.T.z() << "]\n";
  }
  return o.str();
}

void saveStereoRig(const StereoRig& rig, const std::string& path) {
  // Whole or not at all: a calibration file half written by a stop would be read as another rig.
  writeFileAtomically(path, stereoRigToYaml(rig));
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
