#include "batch/plots.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <optional>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "rhecs/engine/stats.hpp"

namespace rhecs::app {

namespace {

std::string join(const std::vector<std::string>& labels) {
  std::string s;
  for (const auto& l : labels) s += (s.empty() ? "" : " / ") + l;
  return s;
}

void text(cv::Mat& im, const std::string& s, cv::Point p, double scale = 0.4, cv::Scalar c = {40, 40, 40}) {
  cv::putText(im, s, p, cv::FONT_HERSHEY_SIMPLEX, scale, c, 1, cv::LINE_AA);
}

std::string fileName(const std::string& metric) {
  std::string f = metric;
  for (char& c : f)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '_') c = '_';
  return f;
}

/// Per variant (in order of appearance): its labels, and the metric's values over its successful runs.
using Variants = std::vector<std::pair<std::vector<std::string>, std::vector<double>>>;
Variants byVariant(const std::vector<BatchResult>& results, std::size_t m) {
  Variants out;
  std::map<std::vector<std::string>, std::size_t> index;
  for (const BatchResult& r : results) {
    auto [it, added] = index.try_emplace(r.run.labels, out.size());
    if (added) out.push_back({r.run.labels, {}});
    if (r.measured() && !std::isnan(r.metrics[m])) out[it->second].second.push_back(r.metrics[m]);
  }
  return out;
}

/// The value axis of one metric's plots: from its least to its greatest value, log10 when they
/// are positive and span more than two decades.
struct Scale {
  double a = 0, b = 1;
  bool log = false;
  double operator()(double x) const { return log ? std::log10(x) : x; }
  double fraction(double x) const { return ((*this)(x) - a) / (b - a); }  ///< 0 at the least value, 1 at the greatest
};

std::optional<Scale> scaleOf(const std::vector<std::pair<std::vector<std::string>, std::vector<double>>>& variants) {
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& [labels, v] : variants)
    for (double x : v) lo = std::min(lo, x), hi = std::max(hi, x);
  if (!(hi >= lo)) return std::nullopt;  // no values at all
  Scale s;
  s.log = lo > 0 && hi / lo > 100;
  s.a = s(lo), s.b = s(hi);
  if (s.b - s.a < 1e-12) s.a -= 0.5, s.b += 0.5;
  return s;
}

/// Per variant: the quartiles as a box, the median in red, whiskers from min to max.
cv::Mat boxPlot(const std::string& metric, const Variants& variants, const Scale& scale) {
  const int n = static_cast<int>(variants.size()), plot_w = std::max(560, 36 * n), left = 70, top = 30, plot_h = 300;
  const int legend_h = 14 * n + 20;
  cv::Mat im(top + plot_h + 40 + legend_h, left + plot_w + 20, CV_8UC3, cv::Scalar(255, 255, 255));
  auto y = [&](double x) { return top + static_cast<int>(std::lround(plot_h * (1 - scale.fraction(x)))); };
  cv::rectangle(im, {left, top}, {left + plot_w, top + plot_h}, {120, 120, 120});
  text(im, metric + (scale.log ? " (log scale)" : "") + ": quartiles, median (red), min..max over the seeds", {left, 18}, 0.42);
  for (int t = 0; t <= 4; ++t) {
    const double at = scale.a + (scale.b - scale.a) * t / 4, v = scale.log ? std::pow(10.0, at) : at;
    char s[32];
    std::snprintf(s, sizeof s, "%.3g", v);
    cv::line(im, {left - 4, y(v)}, {left + plot_w, y(v)}, {230, 230, 230});
    text(im, s, {4, y(v) + 4});
  }
  for (int i = 0; i < n; ++i) {
    const auto& [labels, v] = variants[static_cast<std::size_t>(i)];
    const int cx = left + static_cast<int>((i + 0.5) * plot_w / n), half = std::max(4, plot_w / n / 4);
    text(im, std::to_string(i), {cx - 4, top + plot_h + 16});
    text(im, std::to_string(i) + ": " + join(labels), {left, top + plot_h + 40 + 14 * i});
    if (v.empty()) continue;
    const cv::Scalar c(180, 110, 30);
    cv::line(im, {cx, y(percentile(v, 0))}, {cx, y(percentile(v, 1))}, c);
    cv::rectangle(im, {cx - half, y(percentile(v, 0.75))}, {cx + half, y(percentile(v, 0.25))}, c, cv::FILLED);
    cv::line(im, {cx - half - 2, y(percentile(v, 0.5))}, {cx + half + 2, y(percentile(v, 0.5))}, {20, 20, 160}, 2);
  }
  return im;
}

/// The median over the seeds of each variant of a batch of two axes: axis 1 down, axis 2 across.
cv::Mat heatMap(const std::string& metric, const BatchAxis& rows, const BatchAxis& cols, const Variants& variants,
                const Scale& scale) {
  const int cell = 70, l2 = 110, t2 = 62;
  cv::Mat heat(t2 + cell * static_cast<int>(rows.labels.size()) + 10, l2 + cell * static_cast<int>(cols.labels.size()) + 10, CV_8UC3,
               cv::Scalar(255, 255, 255));
  text(heat, metric + ", median" + (scale.log ? " (colour: log)" : ""), {8, 18}, 0.45);
  text(heat, "rows: " + rows.name + ", columns: " + cols.name, {8, 36});
  for (std::size_t r = 0; r < rows.labels.size(); ++r) text(heat, rows.labels[r], {8, t2 + cell * static_cast<int>(r) + cell / 2});
  for (std::size_t c = 0; c < cols.labels.size(); ++c) text(heat, cols.labels[c], {l2 + cell * static_cast<int>(c) + 4, t2 - 4});
  for (const auto& [labels, v] : variants) {
    if (v.empty() || labels.size() != 2) continue;
    const auto r = std::find(rows.labels.begin(), rows.labels.end(), labels[0]) - rows.labels.begin();
    const auto c = std::find(cols.labels.begin(), cols.labels.end(), labels[1]) - cols.labels.begin();
    const double med = percentile(v, 0.5), f = std::clamp(scale.fraction(med), 0.0, 1.0);
    cv::Mat one(1, 1, CV_8U, cv::Scalar(static_cast<int>(f * 255)));
    cv::Mat coloured;
    cv::applyColorMap(one, coloured, cv::COLORMAP_VIRIDIS);
    const cv::Vec3b col = coloured.at<cv::Vec3b>(0, 0);
    const cv::Rect box_px(l2 + cell * static_cast<int>(c), t2 + cell * static_cast<int>(r), cell - 2, cell - 2);
    cv::rectangle(heat, box_px, cv::Scalar(col[0], col[1], col[2]), cv::FILLED);
    char s[32];
    std::snprintf(s, sizeof s, "%.3g", med);
    text(heat, s, {box_px.x + 6, box_px.y + cell / 2}, 0.4, f > 0.6 ? cv::Scalar(0, 0, 0) : cv::Scalar(255, 255, 255));
  }
  return heat;
}

}  // namespace

std::vector<std::string> writeBatchPlots(const BatchSpec& spec, const std::vector<BatchResult>& results) {
  std::vector<std::string> files;
  auto write = [&](const std::string& metric, const char* kind, const cv::Mat& im) {
    const std::string f = (std::filesystem::path(spec.output) / (fileName(metric) + kind)).string();
    if (cv::imwrite(f, im)) files.push_back(f);
  };
  for (std::size_t m = 0; m < spec.metrics.size(); ++m) {
    const Variants variants = byVariant(results, m);
    const std::optional<Scale> scale = scaleOf(variants);
    if (!scale) continue;
    write(spec.metrics[m], ".box.png", boxPlot(spec.metrics[m], variants, *scale));
    if (spec.axes.size() == 2) write(spec.metrics[m], ".heat.png", heatMap(spec.metrics[m], spec.axes[0], spec.axes[1], variants, *scale));
  }
  return files;
}

}  // namespace rhecs::app
