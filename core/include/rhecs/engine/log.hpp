#pragma once
// Logging. The engine hands every stage a Logger (Config::log() at construction and close,
// Frame::log() in process()); no stage writes to stdout or stderr itself. Every line carries
// its level, its source (the stage's name) and, from process(), the frame number:
//
//   info  task frame 412: reach -> grasp
//   warn  ik frame 3: holding: the point 'object_marker' is not seen
//
// A small logger of our own rather than spdlog: it is part of the plugin ABI (plugins built out
// of tree include this header), and what it must do is one whole line per message to one sink
// per run; spdlog's headers and its fmt version would become every plugin's build dependency.
#include <cstdint>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

namespace rhecs {

enum class LogLevel { Debug, Info, Warn, Error, Off };
std::string_view toString(LogLevel level);
/// "debug", "info", "warn", "error" or "off"; nullopt for anything else.
std::optional<LogLevel> parseLogLevel(std::string_view text);

/// Where a run's lines go. Thread-safe: stages on different threads log at once, and each line
/// is written whole (and flushed) before the next.
class LogSink {
 public:
  virtual ~LogSink() = default;
  virtual void write(LogLevel level, std::string_view line) = 0;
};
/// Lines to an open stream (stderr, say); the stream stays the caller's.
std::shared_ptr<LogSink> streamLogSink(std::FILE* stream);
/// Lines to a file, created or truncated; throws std::runtime_error naming the file if it cannot.
std::shared_ptr<LogSink> fileLogSink(const std::string& path);

/// A source's handle on the run's sink: lines below `threshold` are dropped before they are
/// formatted. A default-constructed Logger drops everything.
class Logger {
 public:
  Logger() = default;
  Logger(std::shared_ptr<LogSink> sink, LogLevel threshold, std::string source);

  bool enabled(LogLevel level) const { return sink_ && level >= threshold_ && level != LogLevel::Off; }
  void log(LogLevel level, std::string_view message, std::optional<std::uint64_t> frame = std::nullopt) const;
  void debug(std::string_view m) const { log(LogLevel::Debug, m); }
  void info(std::string_view m) const { log(LogLevel::Info, m); }
  void warn(std::string_view m) const { log(LogLevel::Warn, m); }
  void error(std::string_view m) const { log(LogLevel::Error, m); }

  const std::string& source() const { return source_; }
  LogLevel threshold() const { return threshold_; }
  /// The same sink and threshold for another source (the engine's logger makes the stages').
  Logger forSource(std::string source) const { return Logger(sink_, threshold_, std::move(source)); }

 private:
  std::shared_ptr<LogSink> sink_;
  LogLevel threshold_ = LogLevel::Off;
  std::string source_;
};

/// A Logger bound to one frame: what Frame::log() returns.
class FrameLogger {
 public:
  FrameLogger(const Logger& logger, std::uint64_t frame) : logger_(logger), frame_(frame) {}
  bool enabled(LogLevel level) const { return logger_.enabled(level); }
  void log(LogLevel level, std::string_view m) const { logger_.log(level, m, frame_); }
  void debug(std::string_view m) const { log(LogLevel::Debug, m); }
  void info(std::string_view m) const { log(LogLevel::Info, m); }
  void warn(std::string_view m) const { log(LogLevel::Warn, m); }
  void error(std::string_view m) const { log(LogLevel::Error, m); }

 private:
  const Logger& logger_;
  std::uint64_t frame_;
};

/// printf into a std::string, for messages: formatted("%.3f mm", e).
std::string formatted(const char* format, ...) __attribute__((format(printf, 1, 2)));

}  // namespace rhecs
