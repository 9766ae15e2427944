#pragma once
// The one reader of the text files rhecs is given: pipelines, batch files, calibration and finger
// files, results.csv. Whatever path it is handed, it returns or says why not; it never blocks on
// a device or a FIFO (`base: /dev/zero`) nor swallows a file that cannot be a configuration.
#include <cstddef>
#include <string>

namespace rhecs {

/// A configuration file larger than this is refused: no pipeline, batch or calibration file is
/// near it, and a path given by mistake (a video, a disk image) fails at once.
constexpr std::size_t kMaxConfigFileBytes = 16u << 20;

struct TextFile {
  std::string text;
  std::string error;  ///< why it could not be read ("no such file", "not a regular file (a folder)", ...); empty: read
  bool ok() const { return error.empty(); }
};

/// The whole of the regular file at path, of at most max_bytes.
TextFile readTextFile(const std::string& path, std::size_t max_bytes = kMaxConfigFileBytes);

}  // namespace rhecs
