#pragma once
// A taught place (paper §3; domain/README.md §5.6): the image coordinates, in both views, of a
// feature put where the task is to put it, measured by the cameras themselves (the mean over
// some frames), so that reaching them again needs no calibrated model. Written by
// control.teach_place, read by control.pick_place (place_file).
#include <Eigen/Core>
#include <string>

namespace rhecs {

struct TaughtPlace {
  std::string feature;                                ///< what was shown at the place (the object's marker)
  Eigen::Vector4d pixel_px = Eigen::Vector4d::Zero();  ///< its mean distorted pixels (u1, v1, u2, v2)
  Eigen::Vector4d spread_px = Eigen::Vector4d::Zero(); ///< their standard deviation over the frames
  int frames = 0;                                     ///< frames the mean is over
  int image_width_px = 0, image_height_px = 0;        ///< of the views it was seen in
};

/// Whether image coordinates (u1, v1, u2, v2) lie inside a width × height image, both views.
inline bool insideImage(const Eigen::Vector4d& px, int width_px, int height_px) {
  for (int i = 0; i < 4; i += 2)
    if (!(px[i] >= 0 && px[i] <= width_px && px[i + 1] >= 0 && px[i + 1] <= height_px)) return false;
  return true;
}

/// The file's YAML text; taughtPlaceFromYaml reads it back exactly.
std::string taughtPlaceToYaml(const TaughtPlace& t);
/// Parses a taught place; errors as "file:line:col: key: what" (unknown or missing key, a
/// pixel not finite or outside the image, no frames).
TaughtPlace taughtPlaceFromYaml(const std::string& text, const std::string& file);
/// Reads PATH (taughtPlaceFromYaml); throws std::runtime_error naming it.
TaughtPlace loadTaughtPlace(const std::string& path);

}  // namespace rhecs
