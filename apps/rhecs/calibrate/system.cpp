#include "system.hpp"

#include <cstdio>
#include <filesystem>
#include <stdexcept>

#include "rhecs/engine/output_file.hpp"
#include "rhecs/text_file.hpp"

namespace rhecs::calib {

namespace fs = std::filesystem;

namespace {
std::string line(const char* format, auto... values) {
  char buffer[256];
  std::snprintf(buffer, sizeof buffer, format, values...);
  return buffer;
}
std::string cell(const Eigen::Vector2d& e) { return line("%9.4f %9.4f %8.4f", e.x(), e.y(), e.norm()); }
}  // namespace

std::string poseLogPath(const std::string& recording) {
  std::error_code ec;
  return fs::is_directory(recording, ec) ? (fs::path(recording) / "poses.csv").string() : recording;
}

std::vector<FingertipObservation> readPoseLog(const std::string& recording) {
  const std::string path = poseLogPath(recording);
  const TextFile file = readTextFile(path);
  if (!file.ok()) throw std::runtime_error(path + ": " + file.error);
  return observationsFromCsv(file.text, path);
}

std::string systemReport(const SystemCalibration& r) {
  std::string out = line("residuals at the solution (projected - measured), px:\n  %-8s %9s %9s %8s   %9s %9s %8s\n", "pose",
                         "du1", "dv1", "|e1|", "du2", "dv2", "|e2|");
  for (const PoseResidual& p : r.residuals)
    out += line("  %-8s ", p.pose.c_str()) + cell(p.error_px[0]) + "   " + cell(p.error_px[1]) + "\n";
  out += line("parameters (1 sigma):\n  %-22s %14s %12s\n", "name", "value", "sigma");
  for (const ParameterEstimate& e : r.parameters) out += line("  %-22s %14.8f %12.8f\n", e.name.c_str(), e.value, e.std);
  out += line("conditioning (smallest relative eigenvalue of the normalised JtJ) %.3g\n", r.relative_eigenvalue);
  out += line("rms %.4f px before, %.4f px after (%zu poses, %d iterations)\n", r.initial_rms_px, r.rms_px,
              r.residuals.size(), r.iterations);
  return out;
}

std::string defaultOutput(const std::string& recording, const std::string& name) {
  return (fs::path(poseLogPath(recording)).parent_path() / name).string();
}

void writeSystemCalibration(const SystemCalibration& r, const std::string& rig_path, const std::string& finger_path) {
  const std::string finger_yaml = fingerKinematicsToYaml(r.finger), rig_yaml = stereoRigToYaml(r.rig);
  writeFileAtomically(rig_path, rig_yaml);
  writeFileAtomically(finger_path, finger_yaml);
}

}  // namespace rhecs::calib
