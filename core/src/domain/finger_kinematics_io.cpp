#include <yaml-cpp/yaml.h>

#include <fstream>
#include <iomanip>
#include <set>
#include <sstream>
#include <stdexcept>

#include "rhecs/domain/finger_kinematics.hpp"
#include "rhecs/text_file.hpp"
#include "yaml_errors.hpp"

namespace rhecs {

namespace {
using detail::failAt;
double number(const std::string& file, const YAML::Node& n, const std::string& key) { return detail::readNumber(file, n, key); }
Eigen::Vector3d vec3(const std::string& file, const YAML::Node& n, const std::string& key) {
  return detail::readVector<3>(file, n, key);
}
}  // namespace

FingerKinematics fingerKinematicsFromYaml(const std::string& text, const std::string& file) {
  const YAML::Node root = detail::parseYaml(text, file);
  FingerGeometry g;
  JointLimits l;
  if (root.IsNull()) return FingerKinematics(g, l);
  if (!root.IsMap()) throw std::runtime_error(file + ": a finger file is a map of 'key: value'");
  const std::set<std::string> known = {"l1_m", "l2_m", "l3_m", "l4_m", "base_m", "base_rotation_rad", "joint_offset_rad",
                                       "joint_min_rad", "joint_max_rad", "max_speed_rad_s"};
  for (auto it = root.begin(); it != root.end(); ++it) {
    const YAML::Node key = it->first, value = it->second;  // copies: it-> yields a temporary
    const std::string k = key.Scalar();
    if (!known.count(k)) failAt(file, key, k, "unknown key; valid: l1_m l2_m l3_m l4_m base_m base_rotation_rad joint_offset_rad joint_min_rad joint_max_rad max_speed_rad_s");
    if (k == "l1_m") g.l1_m = number(file, value, k);
    else if (k == "l2_m") g.l2_m = number(file, value, k);
    else if (k == "l3_m") g.l3_m = number(file, value, k);
    else if (k == "l4_m") g.l4_m = number(file, value, k);
    else if (k == "base_m") g.base_m = vec3(file, value, k);
    else if (k == "base_rotation_rad") g.base_rotation_rad = vec3(file, value, k);
    else if (k == "joint_offset_rad") g.joint_offset_rad = vec3(file, value, k);
    else if (k == "joint_min_rad") l.min_rad = vec3(file, value, k);
    else if (k == "joint_max_rad") l.max_rad = vec3(file, value, k);
    else if (k == "max_speed_rad_s") l.max_speed_rad_s = vec3(file, value, k);
  }
  if (!(g.l3_m > 0 && g.l4_m > 0 && g.l2_m >= 0)) throw std::runtime_error(file + ": link lengths must be positive (l2_m may be 0)");
  if (!(l.min_rad.array() < l.max_rad.array()).all()) throw std::runtime_error(file + ": joint_min_rad must be below joint_max_rad");
  if (!(l.max_speed_rad_s.array() > 0).all()) throw std::runtime_error(file + ": max_speed_rad_s must be positive");
  return FingerKinematics(g, l);
}

FingerKinematics loadFingerKinematics(const std::string& path) {
  const TextFile file = readTextFile(path);
  if (!file.ok()) throw std::runtime_error(path + ": cannot load the finger file: " + file.error);
  return fingerKinematicsFromYaml(file.text, path);
}

std::string fingerKinematicsToYaml(const FingerKinematics& f) {
  const FingerGeometry& g = f.geometry();
  const JointLimits& l = f.limits();
  std::ostringstream o;
  o << std::setprecision(17);
  auto v = [&](const Eigen::Vector3d& x) {
    std::ostringstream s;
    s << std::setprecision(17) << "[" << x[0] << ", " << x[1] << ", " << x[2] << "]";
    return s.str();
  };
  o << "# rhecs finger geometry (see core/include/rhecs/domain/finger_kinematics.hpp)\n"
    << "l1_m: " << g.l1_m << "\nl2_m: " << g.l2_m << "\nl3_m: " << g.l3_m << "\nl4_m: " << g.l4_m << "\nbase_m: " << v(g.base_m)
    << "\nbase_rotation_rad: " << v(g.base_rotation_rad)
    << "\njoint_offset_rad: " << v(g.joint_offset_rad) << "\njoint_min_rad: " << v(l.min_rad)
    << "\njoint_max_rad: " << v(l.max_rad) << "\nmax_speed_rad_s: " << v(l.max_speed_rad_s) << "\n";
  return o.str();
}

}  // namespace rhecs
