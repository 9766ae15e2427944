#pragma once
// `rhecs calibrate system` as functions (issue 14): the recording in, the report and the
// corrected files out, around calibrateSystem (rhecs/domain/system_calibration.hpp). No
// command line here: the tool parses and prints.
#include <string>
#include <vector>

#include "rhecs/domain/system_calibration.hpp"

namespace rhecs::calib {

/// RECORDING/poses.csv when `recording` is a folder, else the file itself.
std::string poseLogPath(const std::string& recording);
/// The pose log's rows; throws std::runtime_error naming the file (and line) when it cannot.
std::vector<FingertipObservation> readPoseLog(const std::string& recording);

/// The per-pose residuals (px, both cameras), the parameter table with 1σ, the rms before and after.
std::string systemReport(const SystemCalibration& result);

/// Where the corrected files go by default: next to the pose log, rig.yaml and finger.yaml.
std::string defaultOutput(const std::string& recording, const std::string& name);
/// The corrected rig (saveStereoRig) and finger, each whole or not at all; both are rendered
/// before either is written, so a finger that cannot be written as YAML writes no rig either.
void writeSystemCalibration(const SystemCalibration& result, const std::string& rig_path, const std::string& finger_path);

}  // namespace rhecs::calib
