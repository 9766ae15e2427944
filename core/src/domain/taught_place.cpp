#include "rhecs/domain/taught_place.hpp"

#include <cmath>
#include <iomanip>
#include <set>
#include <sstream>
#include <stdexcept>

#include "rhecs/text_file.hpp"
#include "yaml_errors.hpp"

namespace rhecs {

namespace {
std::string list(const Eigen::Vector4d& v) {
  std::ostringstream s;
  s << std::setprecision(17) << "[" << v[0] << ", " << v[1] << ", " << v[2] << ", " << v[3] << "]";
  return s.str();
}

int positiveInt(const std::string& file, const YAML::Node& n, const std::string& key) {
  const double d = detail::readNumber(file, n, key);
  if (!(d >= 1 && d <= 1e6 && d == std::floor(d))) detail::failAt(file, n, key, "expected a whole number from 1 to 1e6");
  return static_cast<int>(d);
}

Eigen::Vector4d finiteVector(const std::string& file, const YAML::Node& n, const std::string& key) {
  const Eigen::Vector4d v = detail::readVector<4>(file, n, key);
  if (!v.allFinite()) detail::failAt(file, n, key, "every number must be finite");
  return v;
}
}  // namespace

std::string taughtPlaceToYaml(const TaughtPlace& t) {
  std::ostringstream o;
  o << "# rhecs taught place (core/include/rhecs/domain/taught_place.hpp): the feature's mean distorted\n"
    << "# pixels (u1, v1, u2, v2) when it sat at the place point, and their spread over the frames\n"
    << "feature: " << t.feature << "\npixel_px: " << list(t.pixel_px) << "\nspread_px: " << list(t.spread_px)
    << "\nframes: " << t.frames << "\nimage_size_px: [" << t.image_width_px << ", " << t.image_height_px << "]\n";
  return o.str();
}

TaughtPlace taughtPlaceFromYaml(const std::string& text, const std::string& file) {
  const YAML::Node root = detail::parseYaml(text, file);
  if (!root.IsMap()) throw std::runtime_error(file + ": a taught place file is a map of 'key: value'");
  const std::set<std::string> known = {"feature", "pixel_px", "spread_px", "frames", "image_size_px"};
  std::set<std::string> seen;
  TaughtPlace t;
  YAML::Node pixel_node;
  for (auto it = root.begin(); it != root.end(); ++it) {
    const YAML::Node key = it->first, value = it->second;  // copies: it-> yields a temporary
    const std::string k = key.Scalar();
    if (!known.count(k)) detail::failAt(file, key, k, "unknown key; valid: feature pixel_px spread_px frames image_size_px");
    seen.insert(k);
    if (k == "feature") t.feature = value.Scalar();
    else if (k == "pixel_px") t.pixel_px = finiteVector(file, value, k), pixel_node = value;
    else if (k == "spread_px") t.spread_px = finiteVector(file, value, k);
    else if (k == "frames") t.frames = positiveInt(file, value, k);
    else if (k == "image_size_px") {
      if (!value.IsSequence() || value.size() != 2) detail::failAt(file, value, k, "expected [width, height]");
      t.image_width_px = positiveInt(file, value[0], k), t.image_height_px = positiveInt(file, value[1], k);
    }
  }
  for (const char* k : {"feature", "pixel_px", "frames", "image_size_px"})
    if (!seen.count(k)) throw std::runtime_error(file + ": the taught place has no '" + k + "'");
  if (!insideImage(t.pixel_px, t.image_width_px, t.image_height_px))
    detail::failAt(file, pixel_node, "pixel_px",
                   "outside the " + std::to_string(t.image_width_px) + "x" + std::to_string(t.image_height_px) + " image");
  return t;
}

TaughtPlace loadTaughtPlace(const std::string& path) {
  const TextFile file = readTextFile(path);
  if (!file.ok())
    throw std::runtime_error(path + ": cannot load the taught place (control.teach_place writes it): " + file.error);
  return taughtPlaceFromYaml(file.text, path);
}

}  // namespace rhecs
