#include "batch/report.hpp"

#include <algorithm>
#include <filesystem>
#include <limits>
#include <sstream>
#include <vector>

#include "batch/batch.hpp"
#include "batch/plots.hpp"
#include "rhecs/engine/output_file.hpp"
#include "rhecs/text_file.hpp"

namespace rhecs::app {

namespace fs = std::filesystem;

namespace {

std::string escaped(const std::string& s) {
  std::string out;
  for (const char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string fileText(const fs::path& path, const std::string& what) {
  const TextFile f = readTextFile(path.string(), std::numeric_limits<std::size_t>::max());
  if (!f.ok()) throw ReportInputError(path.string() + ": " + f.error + " (" + what + ")");
  return f.text;
}

std::vector<std::string> linesOf(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

/// summary.csv as a table whose columns sort on a click (the page's one script).
std::string summaryTable(const fs::path& summary_csv) {
  const std::vector<std::string> lines = linesOf(fileText(summary_csv, "the batch's summary: rhecs batch writes it"));
  if (lines.empty()) throw ReportInputError(summary_csv.string() + ": empty (not even its header): not a summary.csv");
  std::ostringstream s;
  s << "<table class=\"sortable\" id=\"summary\"><thead><tr>";
  for (const std::string& h : csvSplit(lines[0])) s << "<th title=\"sort by this column\">" << escaped(h) << "</th>";
  s << "</tr></thead><tbody>\n";
  for (std::size_t i = 1; i < lines.size(); ++i) {
    s << "<tr>";
    for (const std::string& f : csvSplit(lines[i])) s << "<td>" << escaped(f) << "</td>";
    s << "</tr>\n";
  }
  s << "</tbody></table>\n";
  return s.str();
}

/// Every plot the batch drew, in the order of its metrics, each SVG inline.
std::string plots(const BatchSpec& spec, const fs::path& dir) {
  std::ostringstream s;
  int n = 0;
  for (const std::string& metric : spec.metrics)
    for (const char* kind : {".box.svg", ".heat.svg"}) {
      const fs::path svg = dir / (plotBaseName(metric) + kind);
      if (std::error_code ec; !fs::exists(svg, ec)) continue;
      const std::string text = fileText(svg, "a plot of the batch");
      const auto at = text.find("<svg");
      if (at == std::string::npos) throw ReportInputError(svg.string() + ": no <svg> element: not a plot");
      s << "<figure><figcaption>" << escaped(svg.filename().string()) << "</figcaption>\n" << text.substr(at) << "</figure>\n";
      ++n;
    }
  if (n == 0) s << "<p>No plots in this folder (rhecs batch draws them with gnuplot; see its warning).</p>\n";
  return s.str();
}

/// The runs that did not end "ok": their variant, status and reason, and the end of their log.
std::string failedRuns(const BatchSpec& spec, const std::vector<BatchResult>& results) {
  std::ostringstream s;
  int n = 0;
  for (const BatchResult& r : results) {
    if (r.status == "ok") continue;
    if (n++ == 0) {
      s << "<table id=\"failed\"><thead><tr><th>run</th>";
      for (const BatchAxis& a : spec.axes) s << "<th>" << escaped(a.name) << "</th>";
      s << "<th>seed</th><th>status</th><th>reason</th></tr></thead><tbody>\n";
    }
    s << "<tr><td>" << r.run.index << "</td>";
    for (const std::string& l : r.run.labels) s << "<td>" << escaped(l) << "</td>";
    s << "<td>" << (r.run.seed ? std::to_string(*r.run.seed) : "") << "</td><td>" << escaped(r.status) << "</td><td>"
      << escaped(r.error);
    const TextFile log = readTextFile(batchLogPath(spec, r.run), std::numeric_limits<std::size_t>::max());
    if (log.ok() && !log.text.empty()) {
      const std::vector<std::string> lines = linesOf(log.text);
      std::string tail;
      for (std::size_t i = lines.size() > 15 ? lines.size() - 15 : 0; i < lines.size(); ++i) tail += lines[i] + "\n";
      s << "<details><summary>the end of its log</summary><pre>" << escaped(tail) << "</pre></details>";
    }
    s << "</td></tr>\n";
  }
  if (n == 0) return "<p id=\"failed\">None: every run ended ok.</p>\n";
  return s.str() + "</tbody></table>\n";
}

// Sorts a table.sortable by the column clicked: as numbers where both cells are, else as text;
// a second click reverses.
constexpr const char* kSortScript = R"(<script>
document.querySelectorAll("table.sortable th").forEach(function (th, column) {
  th.addEventListener("click", function () {
    var body = th.closest("table").tBodies[0];
    var rows = Array.from(body.rows);
    var down = th.dataset.order !== "up";
    th.dataset.order = down ? "up" : "down";
    rows.sort(function (a, b) {
      var x = a.cells[column].textContent, y = b.cells[column].textContent;
      var nx = parseFloat(x), ny = parseFloat(y);
      var order = (!isNaN(nx) && !isNaN(ny)) ? nx - ny : x.localeCompare(y);
      return down ? order : -order;
    });
    rows.forEach(function (row) { body.appendChild(row); });
  });
});
</script>
)";

constexpr const char* kStyle = R"(<style>
body { font-family: sans-serif; margin: 2em; color: #222; }
pre { background: #f6f6f6; padding: 0.8em; overflow-x: auto; }
table { border-collapse: collapse; margin: 0.5em 0; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.5em; text-align: left; vertical-align: top; }
table.sortable th { cursor: pointer; background: #eef; }
figure { margin: 1em 0; }
figcaption { font-size: 0.9em; color: #555; }
</style>
)";

}  // namespace

std::string batchReportHtml(const std::string& dir_text) {
  const fs::path dir(dir_text);
  const fs::path batch_file = dir / kBatchFileCopy;
  const std::string batch_text = fileText(batch_file, "the batch file as it was run: is " + dir_text + " a batch's output folder?");
  BatchLoad load = loadBatchText(batch_text, batch_file.string());
  if (!load.ok()) throw ReportInputError(load.errors.empty() ? batch_file.string() + ": not a batch file" : load.errors[0].str());
  BatchSpec spec = *load.spec;
  spec.output = dir.string();
  std::vector<BatchResult> results;
  try {
    results = readBatchResults(spec, (dir / "results.csv").string());
  } catch (const BatchInputError& e) {
    throw ReportInputError(e.what());
  }
  const auto failed = std::count_if(results.begin(), results.end(), [](const BatchResult& r) { return r.status != "ok"; });
  std::ostringstream s;
  fs::path named = fs::absolute(dir).lexically_normal();
  if (named.filename().empty()) named = named.parent_path();  // "out/" or "."
  const std::string title = "rhecs batch: " + named.filename().string();
  s << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" << escaped(title) << "</title>\n"
    << kStyle << "</head><body>\n<h1>" << escaped(title) << "</h1>\n<p id=\"counts\">" << results.size() << " runs, " << failed
    << " not ok.</p>\n<h2>The batch file</h2>\n<pre id=\"batch\">" << escaped(batch_text) << "</pre>\n"
    << "<h2>Summary</h2>\n<p>Per variant: its runs, those ok, and each metric's median, p90, mean and standard deviation over its "
       "seeds (summary.csv). Click a column's name to sort by it.</p>\n"
    << summaryTable(dir / "summary.csv") << "<h2>Plots</h2>\n" << plots(spec, dir) << "<h2>Runs not ok</h2>\n"
    << failedRuns(spec, results) << kSortScript << "</body></html>\n";
  return s.str();
}

std::string writeBatchReport(const std::string& dir) {
  const std::string html = batchReportHtml(dir);
  const std::string path = (fs::path(dir) / "report.html").string();
  writeFileAtomically(path, html);
  return path;
}

}  // namespace rhecs::app
