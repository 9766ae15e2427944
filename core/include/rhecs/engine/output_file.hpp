#pragma once
// OutputFile: a result or recording file that no stop at any instant can corrupt, and that no
// second run can write at the same time.
//
// Lines go to PATH.partial, each written whole and flushed; commit() syncs it and renames it over
// PATH, so PATH holds either the last committed file or this one, never half of either. While
// it is open, PATH.partial is locked (flock): a second run asking for the same PATH is refused
// at its start, naming the file, instead of one recording silently overwriting the other.
#include <string>
#include <string_view>

namespace rhecs {

class OutputFile {
 public:
  /// Creates PATH's folder, locks and opens PATH.partial. Throws std::runtime_error naming PATH
  /// when it cannot, or when another run holds it.
  explicit OutputFile(std::string path);
  ~OutputFile();  ///< without commit(): PATH is untouched; PATH.partial keeps what was written
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;

  /// One whole line (the newline is added), flushed to the file before this returns.
  void writeLine(std::string_view line);
  /// fsync, then rename PATH.partial → PATH. Throws std::runtime_error on a write error.
  void commit();
  const std::string& path() const { return path_; }

 private:
  std::string path_, partial_;
  int fd_ = -1;
  bool failed_ = false;
};

/// Writes bytes to path whole or not at all: a temporary file in its folder, fsync'ed, renamed
/// over path (a summary, a merged results.csv, a recorded image). Throws std::runtime_error
/// naming path when it cannot. `mode`: the file's permissions from its first byte (0600: a
/// secret key, never readable by others even while it is written).
void writeFileAtomically(const std::string& path, std::string_view bytes, unsigned mode = 0644);

/// All of bytes to the open file descriptor fd, retrying after a signal; false on an error (errno).
bool writeAll(int fd, std::string_view bytes);

}  // namespace rhecs
