#include "rhecs/text_file.hpp"

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace rhecs {

TextFile readTextFile(const std::string& path, std::size_t max_bytes) {
  namespace fs = std::filesystem;
  TextFile out;
  std::error_code ec;
  const fs::file_status status = fs::status(path, ec);
  if (!fs::exists(status)) return out.error = "no such file", out;
  // Checked before opening: opening a FIFO blocks, and reading a device may never end.
  if (!fs::is_regular_file(status))
    return out.error = fs::is_directory(status) ? "not a regular file (a folder)" : "not a regular file (a device or a pipe)", out;
  const std::uintmax_t size = fs::file_size(path, ec);
  if (!ec && size > max_bytes)
    return out.error = "too large for this kind of file (" + std::to_string(size) + " bytes; at most " + std::to_string(max_bytes) + ")", out;
  std::ifstream in(path, std::ios::binary);
  if (!in) return out.error = std::string("cannot open it: ") + std::strerror(errno), out;
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return out.error = "cannot read it", out;
  out.text = std::move(text).str();
  return out;
}

}  // namespace rhecs
