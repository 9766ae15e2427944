#include "rhecs/engine/log.hpp"

#include <cstdarg>
#include <mutex>
#include <stdexcept>
#include <vector>

namespace rhecs {

std::string_view toString(LogLevel level) {
  switch (level) {
    case LogLevel::Debug: return "debug";
    case LogLevel::Info: return "info";
    case LogLevel::Warn: return "warn";
    case LogLevel::Error: return "error";
    case LogLevel::Off: return "off";
  }
  return "?";
}

std::optional<LogLevel> parseLogLevel(std::string_view text) {
  for (LogLevel l : {LogLevel::Debug, LogLevel::Info, LogLevel::Warn, LogLevel::Error, LogLevel::Off})
    if (text == toString(l)) return l;
  return std::nullopt;
}

namespace {

class StreamSink final : public LogSink {
 public:
  StreamSink(std::FILE* stream, bool owned) : stream_(stream), owned_(owned) {}
  ~StreamSink() override {
    if (owned_) std::fclose(stream_);
  }
  void write(LogLevel, std::string_view line) override {
    std::lock_guard lock(mutex_);
    std::fwrite(line.data(), 1, line.size(), stream_);
    std::fputc('\n', stream_);
    std::fflush(stream_);  // a line is on disk before the next: a crash keeps what was said
  }

 private:
  std::mutex mutex_;
  std::FILE* stream_;
  bool owned_;
};

}  // namespace

std::shared_ptr<LogSink> streamLogSink(std::FILE* stream) { return std::make_shared<StreamSink>(stream, false); }

std::shared_ptr<LogSink> fileLogSink(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) throw std::runtime_error("cannot write the log file '" + path + "'");
  return std::make_shared<StreamSink>(f, true);
}

Logger::Logger(std::shared_ptr<LogSink> sink, LogLevel threshold, std::string source)
    : sink_(std::move(sink)), threshold_(threshold), source_(std::move(source)) {}

void Logger::log(LogLevel level, std::string_view message, std::optional<std::uint64_t> frame) const {
  if (!enabled(level)) return;
  std::string line(toString(level));
  line.resize(6, ' ');  // "info  ", "warn  ", "error ": the sources line up
  line += source_;
  if (frame) line += " frame " + std::to_string(*frame);
  line += ": ";
  line += message;
  sink_->write(level, line);
}

std::string formatted(const char* format, ...) {
  va_list args, again;
  va_start(args, format);
  va_copy(again, args);
  const int n = std::vsnprintf(nullptr, 0, format, args);
  va_end(args);
  std::string out(n > 0 ? static_cast<std::size_t>(n) : 0, '\0');
  if (n > 0) std::vsnprintf(out.data(), out.size() + 1, format, again);
  va_end(again);
  return out;
}

}  // namespace rhecs
