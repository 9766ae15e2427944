#pragma once
// Reading the domain's YAML files (calibration, finger geometry), with errors as
// "file:line:col: key: what". Internal to core.
#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <stdexcept>
#include <string>

namespace rhecs::detail {

[[noreturn]] inline void failAt(const std::string& file, const YAML::Node& node, const std::string& key,
                                const std::string& what) {
  const YAML::Mark m = node.Mark();
  std::string message = file;
  // Appends rather than a + chain: GCC 12 misreports -Wrestrict on the chain (PR 105329).
  if (m.line >= 0) message.append(":").append(std::to_string(m.line + 1)).append(":").append(std::to_string(m.column + 1));
  message.append(": ").append(key).append(": ").append(what);
  throw std::runtime_error(message);
}

/// A YAML text parsed, or an error with the parser's place.
inline YAML::Node parseYaml(const std::string& text, const std::string& file) {
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    std::string message = file;
    message.append(":").append(std::to_string(e.mark.line + 1)).append(":").append(std::to_string(e.mark.column + 1));
    message.append(": malformed YAML: ").append(e.msg);
    throw std::runtime_error(message);
  }
}

/// A number, or an error naming the node's place and `key`.
inline double readNumber(const std::string& file, const YAML::Node& node, const std::string& key) {
  try {
    return node.as<double>();
  } catch (const YAML::Exception&) {
    failAt(file, node, key, "expected a number");
  }
}

/// A list of exactly N numbers.
template <int N>
Eigen::Matrix<double, N, 1> readVector(const std::string& file, const YAML::Node& node, const std::string& key) {
  if (!node.IsSequence() || node.size() != N) failAt(file, node, key, "expected a list of " + std::to_string(N) + " numbers");
  Eigen::Matrix<double, N, 1> v;
  for (int i = 0; i < N; ++i) v[i] = readNumber(file, node[i], key);
  return v;
}

}  // namespace rhecs::detail
