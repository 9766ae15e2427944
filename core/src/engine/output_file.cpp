#include "rhecs/engine/output_file.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <atomic>
#include <filesystem>
#include <stdexcept>

namespace rhecs {

namespace {
std::runtime_error ioError(const std::string& what, const std::string& path) {
  return std::runtime_error(what + " '" + path + "': " + std::strerror(errno));
}
}  // namespace

OutputFile::OutputFile(std::string path) : path_(std::move(path)), partial_(path_ + ".partial") {
  std::error_code ec;
  if (const auto dir = std::filesystem::path(path_).parent_path(); !dir.empty()) std::filesystem::create_directories(dir, ec);
  if (ec) throw std::runtime_error("cannot create the folder of '" + path_ + "': " + ec.message());
  // Opened without truncating, so that a run refused by the lock leaves the holder's file alone.
  fd_ = ::open(partial_.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw ioError("cannot write", partial_);
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    ::close(fd_);
    fd_ = -1;
    throw std::runtime_error("another run is writing '" + path_ + "' (it holds '" + partial_ +
                             "'): give this run another file, or wait for that one to end");
  }
  if (::ftruncate(fd_, 0) != 0) throw ioError("cannot truncate", partial_);
}

OutputFile::~OutputFile() {
  if (fd_ >= 0) ::close(fd_);  // closing releases the lock
}

void OutputFile::writeLine(std::string_view line) {
  std::string whole(line);
  whole += '\n';
  // One write for the line: a stop between two calls leaves whole lines only.
  if (!writeAll(fd_, whole)) throw ioError("cannot write", partial_);
}

bool writeAll(int fd, std::string_view bytes) {
  for (std::size_t done = 0; done < bytes.size();) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;  // a signal (a stop request) is not a failure
    if (n <= 0) return false;
    done += static_cast<std::size_t>(n);
  }
  return true;
}

void writeFileAtomically(const std::string& path, std::string_view bytes, unsigned mode) {
  static std::atomic<unsigned> serial{0};  // two threads writing one path do not share a temporary
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(serial++);
  std::error_code ec;
  std::filesystem::remove(tmp, ec);  // a leftover of a process of the same pid: O_EXCL makes it with `mode`
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, static_cast<mode_t>(mode));
  if (fd < 0) throw ioError("cannot write", tmp);
  const bool written = writeAll(fd, bytes) && ::fsync(fd) == 0;
  const int error = errno;
  ::close(fd);
  if (!written || ::rename(tmp.c_str(), path.c_str()) != 0) {
    if (!written) errno = error;
    const std::runtime_error failure = ioError("cannot write", path);
    std::filesystem::remove(tmp, ec);
    throw failure;
  }
}

void OutputFile::commit() {
  if (fd_ < 0) return;
  if (::fsync(fd_) != 0) throw ioError("cannot sync", partial_);
  if (::rename(partial_.c_str(), path_.c_str()) != 0) throw ioError("cannot rename to '" + path_ + "' from", partial_);
  ::close(fd_);
  fd_ = -1;
}

}  // namespace rhecs
