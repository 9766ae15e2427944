#include "rhecs/engine/stats.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <sstream>

#include "text.hpp"

namespace rhecs {

LatencySummary summarizeLatencies(std::vector<float> s) {
  LatencySummary out;
  if (s.empty()) return out;
  double sum = std::accumulate(s.begin(), s.end(), 0.0);
  out.mean = sum / static_cast<double>(s.size());
  // Nearest-rank percentiles.
  auto rank = [&](double q) {
    std::size_t k = static_cast<std::size_t>(std::ceil(q * static_cast<double>(s.size())));
    k = std::clamp<std::size_t>(k, 1, s.size()) - 1;
    std::nth_element(s.begin(), s.begin() + static_cast<long>(k), s.end());
    return static_cast<double>(s[k]);
  };
  out.p50 = rank(0.50);
  out.p99 = rank(0.99);
  out.max = *std::max_element(s.begin(), s.end());
  return out;
}

namespace {
std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}
std::string jsonString(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) out += fmt("\\u%04x", c);
        else out += c;
    }
  }
  return out + "\"";
}
std::string jsonNumber(double v) { return std::isfinite(v) ? text::formatNumber(v) : "null"; }
}  // namespace

std::string RunStats::table() const {
  std::ostringstream o;
  std::size_t w = 5;
  for (auto& s : stages) w = std::max(w, s.name.size());
  char line[256];
  std::snprintf(line, sizeof line, "%-*s %8s %8s %10s %10s %10s %10s %9s\n", static_cast<int>(w), "stage", "frames",
                "skipped", "mean_us", "p50_us", "p99_us", "max_us", "busy_s");
  o << line;
  for (auto& s : stages) {
    std::snprintf(line, sizeof line, "%-*s %8llu %8llu %10.1f %10.1f %10.1f %10.1f %9.3f\n", static_cast<int>(w),
                  s.name.c_str(), static_cast<unsigned long long>(s.frames), static_cast<unsigned long long>(s.skipped),
                  s.mean_us, s.p50_us, s.p99_us, s.max_us, s.busy_s);
    o << line;
  }
  std::snprintf(line, sizeof line,
                "%llu frames in %.3f s (%.1f frames/s), %llu dropped; frame latency p50 %.1f us, p99 %.1f us\n",
                static_cast<unsigned long long>(frames), wall_s, frames_per_s,
                static_cast<unsigned long long>(dropped_frames), frame_latency_p50_us, frame_latency_p99_us);
  o << line;
  for (auto& s : stages)
    for (auto& [k, v] : s.summary) o << s.name << "." << k << " = " << text::formatNumber(v) << "\n";
  return o.str();
}

std::string RunStats::json() const {
  std::ostringstream o;
  o << "{\n  \"pipeline\": " << jsonString(pipeline) << ",\n  \"frames\": " << frames
    << ",\n  \"dropped_frames\": " << dropped_frames << ",\n  \"wall_s\": " << jsonNumber(wall_s)
    << ",\n  \"frames_per_s\": " << jsonNumber(frames_per_s) << ",\n  \"frame_latency_p50_us\": "
    << jsonNumber(frame_latency_p50_us) << ",\n  \"frame_latency_p99_us\": " << jsonNumber(frame_latency_p99_us)
    << ",\n  \"stages\": [";
  for (std::size_t i = 0; i < stages.size(); ++i) {
    const StageStats& s = stages[i];
    o << (i ? "," : "") << "\n    {\"name\": " << jsonString(s.name) << ", \"type\": " << jsonString(s.type)
      << ", \"frames\": " << s.frames << ", \"skipped\": " << s.skipped << ", \"mean_us\": " << jsonNumber(s.mean_us)
      << ", \"p50_us\": " << jsonNumber(s.p50_us) << ", \"p99_us\": " << jsonNumber(s.p99_us)
      << ", \"max_us\": " << jsonNumber(s.max_us) << ", \"busy_s\": " << jsonNumber(s.busy_s) << ", \"summary\": {";
    for (std::size_t k = 0; k < s.summary.size(); ++k)
      o << (k ? ", " : "") << jsonString(s.summary[k].first) << ": " << jsonNumber(s.summary[k].second);
    o << "}}";
  }
  o << "\n  ]\n}\n";
  return o.str();
}

}  // namespace rhecs
