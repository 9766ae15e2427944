#include "image_sequence.hpp"

#include <fnmatch.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <optional>
#include <opencv2/imgcodecs.hpp>
#include <regex>

namespace rhecs::camera {
namespace {

namespace fs = std::filesystem;

/// A printf pattern's file-name part as a regex with the number captured: `image.%04d.pgm` →
/// `image\.(\d{4,})\.pgm`; nullopt when the name has no integer conversion.
std::optional<std::regex> printfRegex(const std::string& name) {
  static const std::regex conversion(R"(%(0?)(\d*)d)");
  std::smatch m;
  if (!std::regex_search(name, m, conversion)) return std::nullopt;
  auto escape = [](const std::string& s) {
    static const std::regex special(R"([.^$|()\[\]{}*+?\\])");
    return std::regex_replace(s, special, R"(\$&)");
  };
  // Zero-padded (%04d): at least that many digits; unpadded (%d, %4d): any number of them.
  const std::string digits = m[1].length() > 0 && m[2].length() > 0 ? "(\\d{" + m[2].str() + ",})" : "(\\d+)";
  return std::regex(escape(m.prefix().str()) + digits + escape(m.suffix().str()));
}

}  // namespace

std::vector<SequenceFile> listSequence(const std::string& pattern) {
  const fs::path p(pattern);
  const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  const std::string name = p.filename().string();
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw SourceError(SourceError::Kind::CannotOpen, "image sequence '" + pattern + "': no folder '" + dir.string() + "'");
  const std::optional<std::regex> numbered = printfRegex(name);
  std::vector<SequenceFile> files;
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
    if (!e.is_regular_file(ec)) continue;
    const std::string file = e.path().filename().string();
    std::smatch m;
    if (numbered ? std::regex_match(file, m, *numbered) : fnmatch(name.c_str(), file.c_str(), 0) == 0)
      files.push_back({e.path().string(), numbered ? std::stod(m[1].str()) : 0.0});
  }
  if (ec) throw SourceError(SourceError::Kind::CannotOpen, "image sequence '" + pattern + "': " + ec.message());
  std::sort(files.begin(), files.end(), [&](const SequenceFile& a, const SequenceFile& b) {
    return numbered ? a.number < b.number : a.path < b.path;
  });
  if (!numbered)
    for (std::size_t i = 0; i < files.size(); ++i) files[i].number = static_cast<double>(i);
  return files;
}

ImageSequence::ImageSequence(const std::string& pattern, bool colour, double sequence_fps)
    : pattern_(pattern), colour_(colour), sequence_fps_(sequence_fps), files_(listSequence(pattern)) {
  if (files_.empty())
    throw SourceError(SourceError::Kind::CannotOpen,
                      "image sequence '" + pattern + "': no file matches (a printf pattern such as image.%04d.png, or a glob such as left*.jpg)");
}

bool ImageSequence::grab() {
  if (next_ >= files_.size()) return false;
  ++next_;
  return true;
}

Image ImageSequence::retrieve() {
  if (next_ == 0) throw SourceError(SourceError::Kind::BadFrame, name() + ": retrieve() before grab()");
  const SequenceFile& file = files_[next_ - 1];
  const cv::Mat m = cv::imread(file.path, colour_ ? cv::IMREAD_COLOR : cv::IMREAD_GRAYSCALE);
  if (m.empty()) throw SourceError(SourceError::Kind::BadFrame, "cannot read the image '" + file.path + "' (missing, or not an image OpenCV decodes)");
  return toImage(m, colour_, file.number / sequence_fps_);
}

}  // namespace rhecs::camera
