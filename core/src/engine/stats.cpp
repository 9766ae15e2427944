#include "rhecs/engine/stats.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <nlohmann/json.hpp>
#include <sstream>

#include "rhecs/engine/engine.hpp"
#include "text.hpp"

namespace rhecs {

double percentile(std::vector<double> v, double q) {
  if (v.empty() || std::isnan(q)) return NAN;
  const double h = std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(h);
  // Only the two order statistics around h are needed: a partial sort, O(n).
  std::nth_element(v.begin(), v.begin() + static_cast<long>(lo), v.end());
  const double below = v[lo];
  if (lo + 1 == v.size()) return below;
  const double above = *std::min_element(v.begin() + static_cast<long>(lo) + 1, v.end());
  return below + (h - static_cast<double>(lo)) * (above - below);
}

namespace {
constexpr double kLowest_us = 0.01, kHighest_us = 1e8, kRatio = 1.01;
const double kLogRatio = std::log(kRatio);
const std::size_t kBuckets = static_cast<std::size_t>(std::ceil(std::log(kHighest_us / kLowest_us) / kLogRatio)) + 2;
}  // namespace

LatencyHistogram::LatencyHistogram() : counts_(kBuckets, 0) {}

void LatencyHistogram::add(double us) {
  if (!(us >= 0)) us = 0;  // NaN or a clock that went back: the first bucket
  const double at = us <= kLowest_us ? 0 : std::log(us / kLowest_us) / kLogRatio + 1;
  counts_[std::min(kBuckets - 1, static_cast<std::size_t>(at))] += 1;
  min_ = n_ ? std::min(min_, us) : us;
  max_ = n_ ? std::max(max_, us) : us;
  sum_ += us, ++n_;
}

double LatencyHistogram::orderStatistic(std::uint64_t k) const {
  if (k == 0) return min_;
  if (k + 1 >= n_) return max_;
  std::uint64_t seen = 0;
  std::size_t b = 0;
  while (seen + counts_[b] <= k) seen += counts_[b++];
  const double centre = b == 0 ? kLowest_us : kLowest_us * std::pow(kRatio, static_cast<double>(b) - 0.5);
  return std::clamp(centre, min_, max_);
}

double LatencyHistogram::quantile(double q) const {
  if (n_ == 0 || std::isnan(q)) return NAN;
  const double h = std::clamp(q, 0.0, 1.0) * static_cast<double>(n_ - 1);
  const auto lo = static_cast<std::uint64_t>(h);
  const double below = orderStatistic(lo);
  return lo + 1 >= n_ ? below : below + (h - static_cast<double>(lo)) * (orderStatistic(lo + 1) - below);
}

LatencySummary LatencyHistogram::summary() const {
  if (n_ == 0) return {};
  return {sum_ / static_cast<double>(n_), quantile(0.50), quantile(0.99), max_};
}

std::vector<LatencyBin> LatencyHistogram::bins(int per_decade) const {
  // Edges rounded to 3 significant digits for the reader, each by edge(k) alone: where two bins
  // are neighbours the first's hi_us is the second's lo_us exactly, but bins without counts are
  // left out, so elsewhere a gap lies between one bin's hi_us and the next one's lo_us.
  const auto edge = [per_decade](long k) {
    const double e = std::pow(10.0, static_cast<double>(k) / per_decade);
    const double scale = std::pow(10.0, 2 - std::floor(std::log10(e)));
    return std::round(e * scale) / scale;
  };
  std::vector<LatencyBin> out;
  for (std::size_t b = 0; b < counts_.size(); ++b) {
    if (counts_[b] == 0) continue;
    const double centre = b == 0 ? kLowest_us : kLowest_us * std::pow(kRatio, static_cast<double>(b) - 0.5);
    const auto k = static_cast<long>(std::floor(std::log10(centre) * per_decade));
    if (out.empty() || edge(k) != out.back().lo_us) out.push_back({edge(k), edge(k + 1), 0});
    out.back().count += counts_[b];
  }
  return out;
}

LatencyDistribution LatencyDistribution::of(const LatencyHistogram& h) {
  const LatencySummary s = h.summary();
  if (h.count() == 0) return {};
  return {h.count(), s.p50, s.p99, s.max, h.bins(10)};
}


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
                "%llu frames in %.3f s (%.1f frames/s; %.3f s with start-up), %llu dropped; frame latency p50 %.1f us, p99 %.1f us\n",
                static_cast<unsigned long long>(frames), run_s, frames_per_s, wall_s,
                static_cast<unsigned long long>(dropped_frames), frame_latency_p50_us, frame_latency_p99_us);
  o << line;
  std::snprintf(line, sizeof line, "source out to command out p50 %.1f us, p99 %.1f us, max %.1f us (%llu frames); RSS %.1f MB, peak %.1f MB\n",
                command_latency.p50_us, command_latency.p99_us, command_latency.max_us,
                static_cast<unsigned long long>(command_latency.count), rss_mb, peak_rss_mb);
  o << line;
  for (auto& s : stages)
    for (auto& [k, v] : s.summary) o << s.name << "." << k << " = " << text::formatNumber(v) << "\n";
  return o.str();
}

namespace {

using Json = nlohmann::ordered_json;  // ordered: the keys in the order written, as a person reads them

/// JSON has no NaN or infinity: a figure that does not exist (no frames) is null.
Json number(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

Json distributionJson(const LatencyDistribution& d) {
  Json bins = Json::array();
  for (const LatencyBin& b : d.bins) bins.push_back({{"lo_us", b.lo_us}, {"hi_us", b.hi_us}, {"count", b.count}});
  return {{"frames", d.count}, {"p50_us", number(d.p50_us)}, {"p99_us", number(d.p99_us)},
          {"max_us", number(d.max_us)}, {"bins", std::move(bins)}};
}

Json statsJson(const RunStats& r) {
  Json stages = Json::array();
  for (const StageStats& s : r.stages) {
    Json summary = Json::object();
    for (const auto& [key, value] : s.summary) summary[key] = number(value);
    stages.push_back({{"name", s.name}, {"type", s.type}, {"frames", s.frames}, {"skipped", s.skipped},
                      {"mean_us", number(s.mean_us)}, {"p50_us", number(s.p50_us)}, {"p99_us", number(s.p99_us)},
                      {"max_us", number(s.max_us)}, {"busy_s", number(s.busy_s)}, {"summary", std::move(summary)}});
  }
  return {{"pipeline", r.pipeline},
          {"frames", r.frames},
          {"dropped_frames", r.dropped_frames},
          {"wall_s", number(r.wall_s)},
          {"run_s", number(r.run_s)},
          {"frames_per_s", number(r.frames_per_s)},
          {"frame_latency_p50_us", number(r.frame_latency_p50_us)},
          {"frame_latency_p99_us", number(r.frame_latency_p99_us)},
          {"command_latency", distributionJson(r.command_latency)},
          {"peak_rss_mb", number(r.peak_rss_mb)},
          {"rss_mb", number(r.rss_mb)},
          {"stages", std::move(stages)}};
}

}  // namespace

std::string RunStats::json() const { return statsJson(*this).dump(2) + "\n"; }

std::string json(const RunResult& result) {
  Json j = statsJson(result.stats);
  Json out = {{"pipeline", j["pipeline"]}, {"status", toString(result.status)}};
  if (!result.error.empty()) out["error"] = result.error;
  for (auto& [key, value] : j.items())
    if (key != "pipeline") out[key] = value;
  return out.dump(2) + "\n";
}

}  // namespace rhecs
