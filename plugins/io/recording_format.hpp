#pragma once
// The stereo recording's format, shared by its writer (io.stereo_recorder) and its reader
// (io.playback), so that the two cannot drift apart:
//
//   DIR/left/NNNNNN.png, DIR/right/NNNNNN.png   camera 1 and camera 2, PNG (lossless), NNNNNN the frame
//   DIR/frames.csv   frame,time_s,stamp1_s,stamp2_s,left,right       one row per recorded frame
//   DIR/truth.csv    frame,time_s,feature,x_m,… (kTruthHeader)       one row per frame and feature
//   DIR/joints.csv   frame,time_s,q1_rad,…,grasping (kJointsHeader)  one row per frame
//
// Numbers are written as the shortest decimal that reads back as the same double (std::to_chars),
// so a replay hands on bit-identical values; a row of frames.csv is written only once both of
// its images are in place.
#include <charconv>
#include <cstdint>
#include <iomanip>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace rhecs::io::recording {

inline constexpr std::string_view kFramesFile = "frames.csv";
inline constexpr std::string_view kTruthFile = "truth.csv";
inline constexpr std::string_view kJointsFile = "joints.csv";
inline constexpr std::string_view kViewFolder[2] = {"left", "right"};

inline constexpr std::string_view kFramesHeader = "frame,time_s,stamp1_s,stamp2_s,left,right";
inline constexpr std::string_view kTruthHeader =
    "frame,time_s,feature,x_m,y_m,z_m,u1_px,v1_px,visible1,u2_px,v2_px,visible2,q1_rad,q2_rad,q3_rad";
inline constexpr std::string_view kJointsHeader =
    "frame,time_s,q1_rad,q2_rad,q3_rad,dq1_rad_s,dq2_rad_s,dq3_rad_s,grasping";

/// The image of view i (0: left) of a frame, relative to the recording's folder.
inline std::string viewFile(int view, std::uint64_t frame) {
  std::ostringstream name;
  name << kViewFolder[view] << '/' << std::setw(6) << std::setfill('0') << frame << ".png";
  return name.str();
}

/// The shortest decimal that reads back as exactly `v` ("nan", "inf" for those).
inline std::string number(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

/// The fields of a CSV row (no quoting: the format never writes a comma inside a field).
inline std::vector<std::string_view> splitRow(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
    if (comma == std::string_view::npos) return fields;
    start = comma + 1;
  }
}

/// A field that must be a whole number or a double, all of it; throws std::invalid_argument saying
/// which column held what.
inline double parseDouble(std::string_view field, std::string_view column) {
  double v = 0;
  const auto r = std::from_chars(field.data(), field.data() + field.size(), v);
  if (field.empty() || r.ec != std::errc() || r.ptr != field.data() + field.size())
    throw std::invalid_argument(std::string(column) + " is '" + std::string(field) + "', not a number");
  return v;
}
inline std::uint64_t parseFrame(std::string_view field, std::string_view column) {
  std::uint64_t v = 0;
  const auto r = std::from_chars(field.data(), field.data() + field.size(), v);
  if (field.empty() || r.ec != std::errc() || r.ptr != field.data() + field.size())
    throw std::invalid_argument(std::string(column) + " is '" + std::string(field) + "', not a frame number (0, 1, ...)");
  return v;
}
inline bool parseBool(std::string_view field, std::string_view column) {
  if (field == "0") return false;
  if (field == "1") return true;
  throw std::invalid_argument(std::string(column) + " is '" + std::string(field) + "', not 0 or 1");
}

}  // namespace rhecs::io::recording
