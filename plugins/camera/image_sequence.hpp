#pragma once
// An image sequence read in order, gaps allowed (OpenCV's CAP_IMAGES stops at the first gap).
#include <string>
#include <vector>

#include "frame_source.hpp"

namespace rhecs::camera {

/// The files of a sequence, in order. `pattern` is a printf pattern with one integer
/// (`image.%04d.pgm`: every file of that form, ordered by its number, whatever is missing between) or a
/// glob (`left*.jpg`: the matching files in name order). Only the file name may vary: the folder is fixed.
struct SequenceFile {
  std::string path;
  double number = 0;  ///< the integer in the name (printf patterns), else the position in the list
};
std::vector<SequenceFile> listSequence(const std::string& pattern);

class ImageSequence : public FrameSource {
 public:
  /// Throws SourceError(CannotOpen) when the folder is missing or no file matches.
  ImageSequence(const std::string& pattern, bool colour, double sequence_fps);
  bool grab() override;
  Image retrieve() override;
  bool live() const override { return false; }
  std::string name() const override { return "image sequence " + pattern_; }
  std::size_t size() const { return files_.size(); }

 private:
  std::string pattern_;
  bool colour_;
  double sequence_fps_;
  std::vector<SequenceFile> files_;
  std::size_t next_ = 0;  // the file grab() takes
};

}  // namespace rhecs::camera
