#include "batch/plots.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>

#include "rhecs/engine/output_file.hpp"
#include "rhecs/engine/stats.hpp"
#include "rhecs/text_file.hpp"
#include "batch/program.hpp"

namespace rhecs::app {

namespace fs = std::filesystem;

namespace {

std::string join(const std::vector<std::string>& labels, std::size_t from = 0) {
  std::string s;
  for (std::size_t i = from; i < labels.size(); ++i) s += (s.empty() ? "" : " / ") + labels[i];
  return s;
}


/// A gnuplot string literal (double quotes: backslash and quote escaped; the terminals are
/// `noenhanced`, so _ and ^ in names stay as they are).
std::string gpString(const std::string& s) {
  std::string q = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') q += '\\';
    q += c == '\n' ? ' ' : c;
  }
  return q + "\"";
}

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

/// The panel and the name along its axis of a run's variant (see BoxPanels).
std::pair<std::string, std::string> placeOf(const BatchSpec& spec, const std::vector<std::string>& labels) {
  if (spec.axes.size() >= 2) return {labels[0], join(labels, 1)};
  return {"", spec.axes.empty() ? "all runs" : join(labels)};
}

/// A tic label: gnuplot reads explicit tic labels as formats, so a % is doubled.
std::string ticLabel(const std::string& s) {
  std::string t;
  for (const char c : s) t += c == '%' ? std::string("%%") : std::string(1, c);
  return gpString(t);
}

/// The metric's finite values over each variant's measured runs, by panel and name; `infinite`
/// counts those left out (±inf: no axis holds them).
using Values = std::map<std::pair<std::string, std::string>, std::vector<double>>;
Values valuesOf(const BatchSpec& spec, const std::vector<BatchResult>& results, std::size_t m, int* infinite = nullptr) {
  Values out;
  for (const BatchResult& r : results) {
    if (!r.measured() || std::isnan(r.metrics[m])) continue;
    if (!std::isfinite(r.metrics[m])) {
      if (infinite) ++*infinite;
      continue;
    }
    out[placeOf(spec, r.run.labels)].push_back(r.metrics[m]);
  }
  return out;
}

/// The value axis shared by every panel: the values and the batch's reference lines, log10
/// when they are all positive and span more than two decades; a margin either side.
struct Range {
  double lo = 0, hi = 1;
  bool log = false;
};
std::optional<Range> rangeOf(const Values& values, const std::vector<BatchReference>& references) {
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& [where, v] : values)
    for (const double x : v) lo = std::min(lo, x), hi = std::max(hi, x);
  if (!(hi >= lo)) return std::nullopt;  // no values at all
  for (const BatchReference& r : references) lo = std::min(lo, r.value), hi = std::max(hi, r.value);
  Range s;
  s.log = lo > 0 && hi / lo > 100;
  if (s.log) {
    s.lo = lo / 1.5, s.hi = hi * 1.5;
  } else {
    const double pad = hi > lo ? 0.06 * (hi - lo) : std::max(0.5, 0.1 * std::abs(hi));
    s.lo = lo - pad, s.hi = hi + pad;
  }
  return s;
}

std::vector<BatchReference> referencesOf(const BatchSpec& spec, std::size_t metric) {
  std::vector<BatchReference> out;
  for (const BatchReference& r : spec.references)
    if (r.metric == metric) out.push_back(r);
  return out;
}

/// The script's frame: both images from one body (`body` plots onto the current terminal), named
/// NAME.png and NAME.svg in the folder gnuplot runs in (rhecs adds suffix='.part' and renames).
std::string bothFormats(const std::string& name, int width_px, int height_px, const std::string& body) {
  std::ostringstream s;
  const std::string size = std::to_string(width_px) + "," + std::to_string(height_px);
  s << "if (!exists(\"suffix\")) suffix = \"\"\n"
    << "do for [format in \"png svg\"] {\n"
    << "  if (format eq \"png\") { set terminal pngcairo noenhanced size " << size << " font \"sans,9\" }\n"
    << "  else { set terminal svg noenhanced size " << size << " font \"sans,9\" background \"white\" }\n"
    << "  set output " << gpString(name + ".") << " . format . suffix\n"
    << body << "  unset output\n}\n";
  return s.str();
}

/// Dashed reference lines across the current panel, each labelled at its left end.
std::string referenceLines(const std::vector<BatchReference>& references) {
  std::ostringstream s;
  int tag = 1;
  for (const BatchReference& r : references) {
    s << "  set arrow " << tag << " from graph 0, first " << num(r.value) << " to graph 1, first " << num(r.value)
      << " nohead dt 2 lw 1.5 lc rgb \"#b03030\" front\n";
    // Alternately at the left and the right end: two figures close together (4 and 6 mm) stay legible.
    s << "  set label " << tag << " " << gpString(r.label + " (" + num(r.value) + ")")
      << (tag % 2 ? " at graph 0.02, first " : " at graph 0.98, first ") << num(r.value) << (tag % 2 ? " left" : " right")
      << " offset 0,0.6 textcolor rgb \"#b03030\" front\n";
    ++tag;
  }
  return s.str();
}

/// What the variants along a box panel's axis vary: the axes after the panels' one.
std::string innerAxes(const BatchSpec& spec) {
  std::vector<std::string> names;
  for (std::size_t i = spec.axes.size() >= 2 ? 1 : 0; i < spec.axes.size(); ++i) names.push_back(spec.axes[i].name);
  return join(names);
}

}  // namespace

std::string plotBaseName(const std::string& metric) {
  std::string f = metric;
  for (char& c : f)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '_') c = '_';
  return f;
}

BoxPanels boxPanels(const BatchSpec& spec, const std::vector<BatchResult>& results) {
  BoxPanels out;
  if (spec.axes.size() >= 2) out.axis = spec.axes[0].name, out.panels = spec.axes[0].labels;
  else out.panels = {""};
  out.variants.resize(out.panels.size());
  for (const BatchResult& r : results) {
    const auto [panel, name] = placeOf(spec, r.run.labels);
    const auto p = std::find(out.panels.begin(), out.panels.end(), panel) - out.panels.begin();
    if (p == static_cast<long>(out.panels.size())) continue;  // not a choice of this batch (cannot happen for its own results)
    std::vector<std::string>& names = out.variants[static_cast<std::size_t>(p)];
    if (std::find(names.begin(), names.end(), name) == names.end()) names.push_back(name);
  }
  // A choice no result has (a shard's, or an interrupted batch's): no panel.
  for (std::size_t p = out.panels.size(); p-- > 0;)
    if (out.variants[p].empty()) out.panels.erase(out.panels.begin() + static_cast<long>(p)), out.variants.erase(out.variants.begin() + static_cast<long>(p));
  return out;
}

std::string boxPlotScript(const BatchSpec& spec, const std::vector<BatchResult>& results, std::size_t metric,
                          const std::string& name) {
  int infinite = 0;
  const Values values = valuesOf(spec, results, metric, &infinite);
  const std::vector<BatchReference> refs = referencesOf(spec, metric);
  const std::optional<Range> range = rangeOf(values, refs);
  if (!range) return "";
  const BoxPanels layout = boxPanels(spec, results);
  if (layout.panels.empty()) return "";
  std::ostringstream s;
  s << "# " << spec.metrics[metric] << " over the seeds of " << spec.file << " (rhecs batch: rerun with gnuplot THIS_FILE)\n";
  // Per panel: x, min, lower quartile, median, upper quartile, max of each variant measured.
  std::size_t most = 1;
  for (std::size_t p = 0; p < layout.panels.size(); ++p) {
    most = std::max(most, layout.variants[p].size());
    s << "$panel" << p << " << EOD\n";
    for (std::size_t i = 0; i < layout.variants[p].size(); ++i) {
      const auto it = values.find({layout.panels[p], layout.variants[p][i]});
      if (it == values.end()) continue;  // no measured run: its name stays on the axis, with no box
      const std::vector<double>& v = it->second;
      s << i << " " << num(percentile(v, 0)) << " " << num(percentile(v, 0.25)) << " " << num(percentile(v, 0.5)) << " "
        << num(percentile(v, 0.75)) << " " << num(percentile(v, 1)) << "\n";
    }
    s << "EOD\n";
  }
  const int panels = static_cast<int>(layout.panels.size()), columns = std::min(panels, 3);
  const int rows = (panels + columns - 1) / columns;
  // The names stand upright under their boxes: the bottom margin (in lines of text) holds the
  // longest, a character about 0.45 of a line wide, and the axis's own label.
  std::size_t longest = 1;
  for (const auto& names : layout.variants)
    for (const std::string& n : names) longest = std::max(longest, n.size());
  const int bottom_lines = 3 + static_cast<int>(std::ceil(0.45 * static_cast<double>(longest)));
  const int panel_w = std::max(320, 48 * static_cast<int>(most)), panel_h = 300 + 13 * bottom_lines;
  std::ostringstream body;
  body << "  set multiplot layout " << rows << "," << columns << " title "
       << gpString(spec.metrics[metric] + ": quartiles (box), median (bar), min to max (whiskers) over the seeds" +
                 (infinite ? " (" + std::to_string(infinite) + " infinite values left out)" : std::string()))
       << "\n"
       << "  set yrange [" << num(range->lo) << ":" << num(range->hi) << "]\n"
       << (range->log ? "  set logscale y\n" : "  unset logscale y\n")
       << "  set grid ytics lc rgb \"#dddddd\"\n  set xtics rotate by 90 right nomirror\n  set bmargin " << bottom_lines
       << "\n  unset key\n"
       << "  set style fill solid 0.35 border lc rgb \"#1f5f9f\"\n  set boxwidth 0.5\n"
       << "  set xlabel " << gpString(innerAxes(spec)) << "\n";
  for (std::size_t p = 0; p < layout.panels.size(); ++p) {
    body << "  set title " << gpString(layout.axis.empty() ? "" : layout.axis + " = " + layout.panels[p]) << "\n"
         << "  set xrange [-0.6:" << num(static_cast<double>(layout.variants[p].size()) - 0.4) << "]\n  set xtics (";
    for (std::size_t i = 0; i < layout.variants[p].size(); ++i) body << (i ? ", " : "") << ticLabel(layout.variants[p][i]) << " " << i;
    body << ")\n" << referenceLines(refs) << "  plot $panel" << p
         << " using 1:3:2:6:5 with candlesticks whiskerbars 0.5 lc rgb \"#1f5f9f\" notitle, \\\n       $panel" << p
         << " using 1:4:4:4:4 with candlesticks lw 2.5 lc rgb \"#c03000\" fs solid 0.35 border lc rgb \"#c03000\" notitle\n";
  }
  body << "  unset multiplot\n";
  s << bothFormats(name, columns * panel_w, rows * panel_h + 40, body.str());
  return s.str();
}

std::string heatMapScript(const BatchSpec& spec, const std::vector<BatchResult>& results, std::size_t metric,
                          const std::string& name) {
  if (spec.axes.size() != 2) return "";
  const BatchAxis& rows = spec.axes[0];
  const BatchAxis& cols = spec.axes[1];
  const Values values = valuesOf(spec, results, metric);
  if (values.empty()) return "";
  std::ostringstream s;
  // The colour bar spans the medians; a label is dark on the palette's light end.
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& [where, v] : values) lo = std::min(lo, percentile(v, 0.5)), hi = std::max(hi, percentile(v, 0.5));
  const bool log = lo > 0 && hi / lo > 100;
  if (hi - lo < 1e-12 * std::max(1.0, std::abs(hi))) lo -= 0.5, hi += 0.5;
  const double light = log ? lo * std::pow(hi / lo, 0.6) : lo + 0.6 * (hi - lo);
  s << "# the median of " << spec.metrics[metric] << " over the seeds of " << spec.file
    << " (rhecs batch: rerun with gnuplot THIS_FILE)\n$cells << EOD\n";
  for (std::size_t r = 0; r < rows.labels.size(); ++r)
    for (std::size_t c = 0; c < cols.labels.size(); ++c)
      if (const auto it = values.find({rows.labels[r], cols.labels[c]}); it != values.end())
        s << c << " " << r << " " << num(percentile(it->second, 0.5)) << "\n";
  s << "EOD\n";
  auto tics = [](const std::vector<std::string>& labels) {
    std::string t = "(";
    for (std::size_t i = 0; i < labels.size(); ++i) t += (i ? ", " : "") + ticLabel(labels[i]) + " " + std::to_string(i);
    return t + ")";
  };
  std::ostringstream body;
  body << "  set title " << gpString(spec.metrics[metric] + ", median over the seeds") << "\n"
       << "  set xlabel " << gpString(cols.name) << "\n  set ylabel " << gpString(rows.name) << "\n"
       << "  set cblabel " << gpString(spec.metrics[metric] + (log ? " (log scale)" : "")) << "\n"
       << "  set xtics " << tics(cols.labels) << " rotate by -30 left\n  set ytics " << tics(rows.labels) << "\n"
       << "  set xrange [-0.5:" << num(static_cast<double>(cols.labels.size()) - 0.5) << "]\n"
       << "  set yrange [" << num(static_cast<double>(rows.labels.size()) - 0.5) << ":-0.5]\n"
       << "  set cbrange [" << num(lo) << ":" << num(hi) << "]\n"
       << (log ? "  set logscale cb\n" : "  unset logscale cb\n")
       // viridis, from dark to light
       << "  set palette defined (0 \"#440154\", 0.25 \"#3b528b\", 0.5 \"#21918c\", 0.75 \"#5ec962\", 1 \"#fde725\")\n"
       << "  set colorbox\n  unset key\n  set style fill solid 1.0 noborder\n"
       << "  plot $cells using 1:2:(0.5):(0.5):3 with boxxyerror fc palette notitle, \\\n"
       << "       $cells using 1:2:(sprintf(\"%.3g\", $3)):($3 > " << num(light)
       << " ? 0 : 0xffffff) with labels textcolor rgb variable notitle\n";
  const int width = 260 + 90 * static_cast<int>(cols.labels.size()), height = 200 + 42 * static_cast<int>(rows.labels.size());
  s << bothFormats(name, width, height, body.str());
  return s.str();
}

namespace {

struct GnuplotRun {
  bool started = false;  ///< false: no gnuplot to run (the other plots cannot be drawn either)
  std::string why;       ///< empty when it drew its images
};

/// Runs `gnuplot -d -e "suffix='.part'" NAME.gp` in `folder` (-d: none of the user's
/// ~/.gnuplot, which would restyle the plots), its messages into the file `messages`.
GnuplotRun runGnuplot(const fs::path& folder, const std::string& script_name, const fs::path& messages) {
  const ProgramRun run = runProgram({"gnuplot", "-d", "-e", "suffix='.part'", script_name}, folder, messages);
  if (!run.started)
    return {false, run.output + " (Debian's gnuplot-nox draws the plots: apt-get install gnuplot-nox)"};
  if (run.ok()) return {true, ""};
  std::string said = run.output;
  while (!said.empty() && std::isspace(static_cast<unsigned char>(said.back()))) said.pop_back();
  if (said.size() > 600) said = "..." + said.substr(said.size() - 600);
  return {true, "gnuplot failed on " + (folder / script_name).string() + ": " + said};
}

}  // namespace

BatchPlots writeBatchPlots(const BatchSpec& spec, const std::vector<BatchResult>& results) {
  BatchPlots out;
  const fs::path folder = fs::absolute(spec.output);
  std::error_code ec;
  fs::create_directories(folder, ec);
  bool can_run = true;
  auto draw = [&](const std::string& name, const std::string& script) {
    if (script.empty() || !can_run) return;  // nothing to draw, or no gnuplot
    try {
      writeFileAtomically((folder / (name + ".gp")).string(), script);
    } catch (const std::exception& e) {
      return out.problems.push_back(e.what());
    }
    const fs::path messages = folder / (name + ".gp.log");
    const GnuplotRun run = runGnuplot(folder, name + ".gp", messages);
    can_run = run.started;
    fs::remove(messages, ec);
    for (const char* format : {".png", ".svg"}) {
      const fs::path part = folder / (name + format + ".part"), image = folder / (name + format);
      if (!run.why.empty()) {
        fs::remove(part, ec);
        continue;
      }
      fs::rename(part, image, ec);  // whole, or the last whole one stays
      if (ec) out.problems.push_back(image.string() + ": " + ec.message());
      else out.files.push_back((fs::path(spec.output) / (name + format)).string());
    }
    if (!run.why.empty()) out.problems.push_back(run.why);
  };
  for (std::size_t m = 0; m < spec.metrics.size(); ++m) {
    const std::string name = plotBaseName(spec.metrics[m]);
    draw(name + ".box", boxPlotScript(spec, results, m, name + ".box"));
    draw(name + ".heat", heatMapScript(spec, results, m, name + ".heat"));
  }
  return out;
}

}  // namespace rhecs::app
