#include "batch/plots.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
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

/// Per variant (in order of appearance), the metric's values over its successful runs.
std::vector<std::pair<std::vector<std::string>, std::vector<double>>> byVariant(const std::vector<BatchResult>& results, std::size_t m) {
  std::vector<std::pair<std::vector<std::string>, std::vector<double>>> out;
  std::map<std::vector<std::string>, std::size_t> index;
  for (const BatchResult& r : results) {
    auto [it, added] = index.try_emplace(r.run.labels, out.size());
    if (added) out.push_back({r.run.labels, {}});
    if (r.status == "ok" && !std::isnan(r.metrics[m])) out[it->second].second.push_back(r.metrics[m]);
  }
  return out;
}

}  // namespace

std::vector<std::string> writeBatchPlots(const BatchSpec& spec, const std::vector<BatchResult>& results) {
  std::vector<std::string> files;
  for (std::size_t m = 0; m < spec.metrics.size(); ++m) {
    const auto variants = byVariant(results, m);
    double lo = INFINITY, hi = -INFINITY;
    for (const auto& [labels, v] : variants)
      for (double x : v) lo = std::min(lo, x), hi = std::max(hi, x);
    if (!(hi >= lo)) continue;  // no values at all
    // A log scale when the values are positive and span more than two decades.
    const bool log_scale = lo > 0 && hi / lo > 100;
    auto scale = [&](double x) { return log_scale ? std::log10(x) : x; };
    double a = scale(lo), b = scale(hi);
    if (b - a < 1e-12) a -= 0.5, b += 0.5;
    const int n = static_cast<int>(variants.size()), plot_w = std::max(560, 36 * n), left = 70, top = 30, plot_h = 300;
    const int legend_h = 14 * n + 20;
    cv::Mat im(top + plot_h + 40 + legend_h, left + plot_w + 20, CV_8UC3, cv::Scalar(255, 255, 255));
    auto y = [&](double x) { return top + static_cast<int>(std::lround(plot_h * (1 - (scale(x) - a) / (b - a)))); };
    cv::rectangle(im, {left, top}, {left + plot_w, top + plot_h}, {120, 120, 120});
    text(im, spec.metrics[m] + (log_scale ? " (log scale)" : "") + ": quartiles, median (red), min..max over the seeds", {left, 18}, 0.42);
    for (int t = 0; t <= 4; ++t) {
      const double v = log_scale ? std::pow(10.0, a + (b - a) * t / 4) : a + (b - a) * t / 4;
      char s[32];
      std::snprintf(s, sizeof s, "%.3g", v);
      const int yy = y(v);
      cv::line(im, {left - 4, yy}, {left + plot_w, yy}, {230, 230, 230});
      text(im, s, {4, yy + 4});
    }
    for (int i = 0; i < n; ++i) {
      const auto& v = variants[static_cast<std::size_t>(i)].second;
      const int cx = left + static_cast<int>((i + 0.5) * plot_w / n), half = std::max(4, plot_w / n / 4);
      text(im, std::to_string(i), {cx - 4, top + plot_h + 16});
      if (v.empty()) continue;
      const cv::Scalar c(180, 110, 30);
      cv::line(im, {cx, y(percentile(v, 0))}, {cx, y(percentile(v, 1))}, c);
      cv::rectangle(im, {cx - half, y(percentile(v, 0.75))}, {cx + half, y(percentile(v, 0.25))}, c, cv::FILLED);
      cv::line(im, {cx - half - 2, y(percentile(v, 0.5))}, {cx + half + 2, y(percentile(v, 0.5))}, {20, 20, 160}, 2);  // the median
    }
    for (int i = 0; i < n; ++i)
      text(im, std::to_string(i) + ": " + join(variants[static_cast<std::size_t>(i)].first), {left, top + plot_h + 40 + 14 * i});
    const std::string box = (std::filesystem::path(spec.output) / (fileName(spec.metrics[m]) + ".box.png")).string();
    if (cv::imwrite(box, im)) files.push_back(box);

    if (spec.axes.size() != 2) continue;
    // Heat map: the median over the seeds, axis 1 down, axis 2 across.
    const BatchAxis &rows = spec.axes[0], &cols = spec.axes[1];
    const int cell = 70, l2 = 110, t2 = 62;
    cv::Mat heat(t2 + cell * static_cast<int>(rows.labels.size()) + 10, l2 + cell * static_cast<int>(cols.labels.size()) + 10, CV_8UC3,
                 cv::Scalar(255, 255, 255));
    text(heat, spec.metrics[m] + ", median" + (log_scale ? " (colour: log)" : ""), {8, 18}, 0.45);
    text(heat, "rows: " + rows.name + ", columns: " + cols.name, {8, 36});
    for (std::size_t r = 0; r < rows.labels.size(); ++r) text(heat, rows.labels[r], {8, t2 + cell * static_cast<int>(r) + cell / 2});
    for (std::size_t c = 0; c < cols.labels.size(); ++c) text(heat, cols.labels[c], {l2 + cell * static_cast<int>(c) + 4, t2 - 4});
    for (const auto& [labels, v] : variants) {
      if (v.empty() || labels.size() != 2) continue;
      const auto r = std::find(rows.labels.begin(), rows.labels.end(), labels[0]) - rows.labels.begin();
      const auto c = std::find(cols.labels.begin(), cols.labels.end(), labels[1]) - cols.labels.begin();
      const double med = percentile(v, 0.5), f = std::clamp((scale(med) - a) / (b - a), 0.0, 1.0);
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
    const std::string hm = (std::filesystem::path(spec.output) / (fileName(spec.metrics[m]) + ".heat.png")).string();
    if (cv::imwrite(hm, heat)) files.push_back(hm);
  }
  return files;
}

}  // namespace rhecs::app
