// rhecs batch's plots: drawn by gnuplot, read back from its SVG (every label a <text> element).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <regex>

#include "helpers.hpp"
#include "batch/batch.hpp"
#include "batch/plots.hpp"
#include "rhecs/text_file.hpp"

namespace fs = std::filesystem;

namespace {

fs::path freshFolder(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

/// The batch file `text` beside a base of a source and a sink (sink.frames_seen = run.frames).
rhecs::BatchSpec batchIn(const fs::path& dir, const std::string& text) {
  std::ofstream(dir / "base.yaml") << "stages:\n  src:  { type: test.source }\n  sink: { type: test.sink, in: { in: src.value } }\n"
                                      "run: { frames: 20 }\n";
  std::ofstream(dir / "batch.yaml") << text;
  const rhecs::BatchLoad b = rhecs::loadBatchFile((dir / "batch.yaml").string());
  EXPECT_TRUE(b.ok()) << (b.errors.empty() ? "" : b.errors[0].str());
  return b.ok() ? *b.spec : rhecs::BatchSpec{};
}

std::vector<rhecs::BatchResult> runTwoAtATime(const rhecs::BatchSpec& spec) {
  rhecs::BatchOptions options;
  options.jobs = 2;
  return rhecs::runBatch(spec, rhecs::test::testRegistry(), options);
}

/// The text of every <text> element of an SVG, trimmed, in document order.
std::vector<std::string> svgTexts(const fs::path& svg) {
  std::ifstream in(svg);
  const std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<std::string> out;
  const std::regex text("<text[^>]*>([^<]*)</text>");
  for (auto it = std::sregex_iterator(s.begin(), s.end(), text); it != std::sregex_iterator(); ++it) {
    std::string t = (*it)[1];
    t.erase(0, t.find_first_not_of(' '));
    t.erase(t.find_last_not_of(' ') + 1);
    out.push_back(t);
  }
  return out;
}

long count(const std::vector<std::string>& v, const std::string& s) { return std::count(v.begin(), v.end(), s); }

/// A PNG's width and height, from its IHDR chunk.
std::pair<int, int> pngSize(const fs::path& png) {
  std::ifstream in(png, std::ios::binary);
  unsigned char h[24] = {};
  in.read(reinterpret_cast<char*>(h), sizeof h);
  EXPECT_EQ(std::string(reinterpret_cast<char*>(h + 1), 3), "PNG") << png;
  auto be32 = [&](int at) { return (h[at] << 24) | (h[at + 1] << 16) | (h[at + 2] << 8) | h[at + 3]; };
  return {be32(16), be32(20)};
}

/// An SVG's width and height, from its <svg> element.
std::pair<int, int> svgSize(const fs::path& svg) {
  std::ifstream in(svg);
  const std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::smatch m;
  if (!std::regex_search(s, m, std::regex("<svg[^>]* width=\"([0-9]+)\" height=\"([0-9]+)\""))) return {0, 0};
  return {std::stoi(m[1]), std::stoi(m[2])};
}

}  // namespace

TEST(BatchPlots, OnePanelPerChoiceOfTheFirstAxisTheVariantsByNameAndTheReferenceLines) {
  const fs::path dir = freshFolder("plots_panels");
  const rhecs::BatchSpec spec = batchIn(dir, R"(base: base.yaml
vary:
  - { name: pace, alternatives: { quick: { stages.sink.params.sleep_us: 0 }, patient: { stages.sink.params.sleep_us: 10 } } }
  - { name: frames, path: run.frames, values: [7, 12, 31] }
repeat: { path: stages.src.params.spin_us, seeds: [0, 1] }
metrics: [sink.frames_seen]
references: { sink.frames_seen: [{ value: 25, label: "a quarter hundred" }] }
output: out
)");
  const auto results = runTwoAtATime(spec);
  ASSERT_EQ(results.size(), 12u);
  const rhecs::app::BatchPlots plots = rhecs::app::writeBatchPlots(spec, results);
  ASSERT_TRUE(plots.problems.empty()) << plots.problems[0];
  const fs::path base = dir / "out" / "sink.frames_seen";
  for (const char* f : {".box.png", ".box.svg", ".box.gp", ".heat.png", ".heat.svg", ".heat.gp"})
    EXPECT_TRUE(fs::exists(base.string() + f)) << f;
  EXPECT_EQ(plots.files.size(), 4u);
  for (const auto& e : fs::directory_iterator(dir / "out")) EXPECT_NE(e.path().extension(), ".part") << e.path();

  // The box plots: a panel per pace, titled by it, each naming the three frame counts along its
  // axis, with the reference line's label; the value axis reaches the reference (25) and the data.
  // (Frame counts that are no multiple of 5, so that no value tick reads as one.)
  const auto box = svgTexts(base.string() + ".box.svg");
  EXPECT_EQ(count(box, "pace = quick"), 1) << ::testing::PrintToString(box);
  EXPECT_EQ(count(box, "pace = patient"), 1);
  for (const char* frames : {"7", "12", "31"}) EXPECT_EQ(count(box, frames), 2) << frames << ": " << ::testing::PrintToString(box);
  EXPECT_EQ(count(box, "frames"), 2);  // each panel's axis says what its variants vary
  EXPECT_EQ(count(box, "a quarter hundred (25)"), 2);
  // The PNG is the same script's other image: the same size as the SVG asks.
  const auto [w, h] = pngSize(base.string() + ".box.png");
  EXPECT_EQ(w, 640);  // two panels of 320 px side by side
  const auto [svg_w, svg_h] = svgSize(base.string() + ".box.svg");
  EXPECT_EQ(svg_w, w);
  EXPECT_EQ(svg_h, h);

  // The heat map: pace down, frames across, each cell the median of frames_seen (= the frames run).
  const auto heat = svgTexts(base.string() + ".heat.svg");
  EXPECT_EQ(count(heat, "pace"), 1);
  EXPECT_EQ(count(heat, "frames"), 1);
  EXPECT_EQ(count(heat, "quick"), 1);
  EXPECT_EQ(count(heat, "patient"), 1);
  EXPECT_EQ(count(heat, "sink.frames_seen, median over the seeds"), 1);
  EXPECT_EQ(count(heat, "sink.frames_seen"), 1);  // the colour bar's label
  // Each frame count as a column label and in both of its column's cells.
  for (const char* frames : {"7", "12", "31"}) EXPECT_EQ(count(heat, frames), 3) << frames << ": " << ::testing::PrintToString(heat);
}

TEST(BatchPlots, ALogAxisWhereTheValuesSpanDecadesAndALinearOneElsewhere) {
  const fs::path dir = freshFolder("plots_log");
  const rhecs::BatchSpec spec = batchIn(dir, R"(base: base.yaml
vary:
  - { name: size, alternatives: { small: {}, middle: {}, large: {} } }
metrics: [sink.frames_seen, stats.frames]
output: out
)");
  std::vector<rhecs::BatchResult> results;
  const double spans[3][2] = {{0.001, 2}, {0.1, 3}, {10, 4}};  // metric 0 spans four decades, metric 1 does not
  for (const rhecs::BatchRun& run : rhecs::expandBatch(spec)) {
    rhecs::BatchResult r;
    r.run = run, r.status = "ok";
    const std::size_t at = std::find(spec.axes[0].labels.begin(), spec.axes[0].labels.end(), run.labels[0]) - spec.axes[0].labels.begin();
    r.metrics = {spans[at][0], spans[at][1]};
    results.push_back(r);
  }
  ASSERT_EQ(results.size(), 3u);
  const rhecs::app::BatchPlots plots = rhecs::app::writeBatchPlots(spec, results);
  ASSERT_TRUE(plots.problems.empty()) << plots.problems[0];
  EXPECT_EQ(plots.files.size(), 4u);  // one axis: box plots only
  const auto log = svgTexts(dir / "out" / "sink.frames_seen.box.svg");
  for (const char* decade : {"0.001", "0.01", "0.1", "1", "10"}) EXPECT_EQ(count(log, decade), 1) << decade << ": " << ::testing::PrintToString(log);
  for (const char* name : {"small", "middle", "large"}) EXPECT_EQ(count(log, name), 1) << name;
  const auto linear = svgTexts(dir / "out" / "stats.frames.box.svg");
  EXPECT_EQ(count(linear, "0.01"), 0);
  EXPECT_GE(count(linear, "2.5"), 1) << ::testing::PrintToString(linear);  // a linear axis ticks between 2 and 4
}

TEST(BatchPlots, WithoutGnuplotTheReasonIsSaidAndNoImageIsLeftHalfWritten) {
  const fs::path dir = freshFolder("plots_no_gnuplot");
  const rhecs::BatchSpec spec = batchIn(dir, "base: base.yaml\nvary:\n  - { name: n, path: run.frames, values: [3, 4] }\n"
                                             "metrics: [sink.frames_seen]\noutput: out\n");
  const auto results = rhecs::runBatch(spec, rhecs::test::testRegistry(), {});
  ASSERT_EQ(results.size(), 2u);
  const std::string path = std::getenv("PATH");
  setenv("PATH", (dir / "nothing_here").c_str(), 1);
  const rhecs::app::BatchPlots plots = rhecs::app::writeBatchPlots(spec, results);
  setenv("PATH", path.c_str(), 1);
  EXPECT_TRUE(plots.files.empty());
  ASSERT_EQ(plots.problems.size(), 1u);
  EXPECT_NE(plots.problems[0].find("gnuplot could not be started"), std::string::npos) << plots.problems[0];
  EXPECT_NE(plots.problems[0].find("gnuplot-nox"), std::string::npos) << plots.problems[0];
  for (const auto& e : fs::directory_iterator(dir / "out"))
    EXPECT_TRUE(e.path().extension() != ".png" && e.path().extension() != ".svg" && e.path().extension() != ".part") << e.path();
  EXPECT_TRUE(fs::exists(dir / "out" / "results.csv"));  // the results do not depend on the plots
}

TEST(BatchPlots, NamesWithQuotesPercentAndMarkupAnInfiniteValueAndAScriptThatRerunsWhereItIs) {
  const fs::path dir = freshFolder("plots_odd_names");
  const rhecs::BatchSpec spec = batchIn(dir, R"(base: base.yaml
vary:
  - { name: share, alternatives: { "a<b&\"c\" 10%": {}, "plain": {} } }
metrics: [sink.frames_seen]
output: out
)");
  std::vector<rhecs::BatchResult> results;
  for (const rhecs::BatchRun& run : rhecs::expandBatch(spec)) {
    rhecs::BatchResult r;
    r.run = run, r.status = "ok", r.metrics = {run.labels[0] == "plain" ? 3.0 : 5.0};
    results.push_back(r);
  }
  results[0].metrics[0] = INFINITY;  // e.g. a rate over zero time: left out, and said so
  rhecs::BatchResult finite = results[0];
  finite.run.seed = 9, finite.metrics = {4.0};
  results.push_back(finite);
  const rhecs::app::BatchPlots plots = rhecs::app::writeBatchPlots(spec, results);
  ASSERT_TRUE(plots.problems.empty()) << plots.problems[0];
  const fs::path svg = dir / "out" / "sink.frames_seen.box.svg";
  const auto texts = svgTexts(svg);
  EXPECT_EQ(count(texts, "a&lt;b&amp;\"c\" 10%"), 1) << ::testing::PrintToString(texts);  // SVG's own escapes
  EXPECT_EQ(count(texts, "plain"), 1);
  EXPECT_NE(texts[0].find("(1 infinite values left out)"), std::string::npos) << texts[0];
  // The kept script redraws its plot where it lies, without rhecs (README: edit it and rerun).
  fs::remove(svg);
  const std::string rerun = "cd '" + (dir / "out").string() + "' && gnuplot sink.frames_seen.box.gp 2>&1";
  EXPECT_EQ(std::system(rerun.c_str()), 0) << rerun;
  EXPECT_EQ(svgTexts(svg), texts);
  EXPECT_FALSE(fs::exists(svg.string() + ".part"));
}

TEST(BatchPlots, AGnuplotThatFailsIsReportedPerPlotAndLeavesNoPartialImage) {
  // A stand-in for gnuplot on PATH that complains and fails: each plot is tried and reported.
  const fs::path dir = freshFolder("plots_gnuplot_fails");
  const rhecs::BatchSpec spec = batchIn(dir, "base: base.yaml\nvary:\n  - { name: a, path: run.frames, values: [3, 4] }\n"
                                             "  - { name: b, path: stages.sink.params.sleep_us, values: [0, 1] }\n"
                                             "metrics: [sink.frames_seen]\noutput: out\n");
  const auto results = rhecs::runBatch(spec, rhecs::test::testRegistry(), {});
  ASSERT_EQ(results.size(), 4u);
  fs::create_directories(dir / "bin");
  std::ofstream(dir / "bin" / "gnuplot") << "#!/bin/sh\necho 'line 3: no such thing' >&2\n: > \"$(pwd)/half.png.part\"\nexit 1\n";
  fs::permissions(dir / "bin" / "gnuplot", fs::perms::owner_all);
  const std::string path = std::getenv("PATH");
  setenv("PATH", ((dir / "bin").string() + ":" + path).c_str(), 1);
  const rhecs::app::BatchPlots plots = rhecs::app::writeBatchPlots(spec, results);
  setenv("PATH", path.c_str(), 1);
  EXPECT_TRUE(plots.files.empty());
  ASSERT_EQ(plots.problems.size(), 2u);  // the box plots and the heat map, each tried
  for (const std::string& why : plots.problems) {
    EXPECT_NE(why.find("gnuplot failed on "), std::string::npos) << why;
    EXPECT_NE(why.find("line 3: no such thing"), std::string::npos) << why;
  }
  for (const auto& e : fs::directory_iterator(dir / "out"))
    EXPECT_TRUE(e.path().extension() != ".png" && e.path().extension() != ".svg") << e.path();
}

TEST(BatchPlots, AReferenceMustNameAMetricAndGiveAValueAndALabel) {
  const fs::path dir = freshFolder("plots_bad_reference");
  std::ofstream(dir / "base.yaml") << "stages:\n  src:  { type: test.source }\n  sink: { type: test.sink, in: { in: src.value } }\n";
  const std::string head = "base: base.yaml\nmetrics: [sink.frames_seen]\noutput: out\n";
  auto errorOf = [&](const std::string& references) {
    std::ofstream(dir / "batch.yaml") << head << references;
    const rhecs::BatchLoad b = rhecs::loadBatchFile((dir / "batch.yaml").string());
    return b.errors.empty() ? std::string("no error") : b.errors[0].str();
  };
  EXPECT_NE(errorOf("references: { sink.nosuch: [{ value: 1, label: x }] }\n").find("batch.yaml:4:15: reference for 'sink.nosuch', which is not one of 'metrics'"),
            std::string::npos) << errorOf("references: { sink.nosuch: [{ value: 1, label: x }] }\n");
  EXPECT_NE(errorOf("references: { sink.frames_seen: [{ value: many, label: x }] }\n").find("batch.yaml:4:34: a reference is { value: NUMBER, label: TEXT }"),
            std::string::npos) << errorOf("references: { sink.frames_seen: [{ value: many, label: x }] }\n");
  EXPECT_NE(errorOf("references: [4, 6]\n").find("batch.yaml:4:13: 'references' maps a metric"), std::string::npos)
      << errorOf("references: [4, 6]\n");
  EXPECT_EQ(errorOf("references: { sink.frames_seen: [{ value: 4, label: \"paper, centre\" }] }\n"), "no error");
}

// ---- rhecs batch report ----

#include "batch/report.hpp"

namespace {

std::string readAll(const fs::path& p) { return rhecs::readTextFile(p.string(), std::numeric_limits<std::size_t>::max()).text; }

long occurrences(const std::string& text, const std::string& what) {
  long n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + what.size())) ++n;
  return n;
}

/// A batch of 2 × 2 variants and 2 seeds whose `fails` alternative throws at frame 5, run, plotted
/// and reported; returns its output folder.
fs::path reportedBatch(const std::string& name) {
  const fs::path dir = freshFolder(name);
  const rhecs::BatchSpec spec = batchIn(dir, R"(base: base.yaml
vary:
  - { name: sink, alternatives: { fine: { stages.sink.params.throw_at: -1 }, "fails & <b>": { stages.sink.params.throw_at: 5 } } }
  - { name: frames, path: run.frames, values: [10, 20] }
repeat: { path: stages.src.params.spin_us, seeds: [0, 1] }
metrics: [sink.frames_seen]
output: out
)");
  const auto results = runTwoAtATime(spec);
  EXPECT_EQ(results.size(), 8u);
  rhecs::writeBatchSummary(spec, results);
  EXPECT_TRUE(rhecs::app::writeBatchPlots(spec, results).problems.empty());
  // A run's log with more lines than the page shows of it (its stages' lines, as a run would write).
  const auto not_ok = std::find_if(results.begin(), results.end(), [](const rhecs::BatchResult& r) { return r.status != "ok"; });
  EXPECT_NE(not_ok, results.end());
  if (not_ok != results.end()) {
    std::ofstream log(rhecs::batchLogPath(spec, not_ok->run));
    for (int i = 1; i <= 20; ++i) log << "info  sink frame " << i << ": line " << i << "\n";
  }
  rhecs::app::writeBatchReport((dir / "out").string());
  return dir / "out";
}

}  // namespace

TEST(BatchReport, OnePageWithTheBatchFileTheSummaryThePlotsAndTheRunsNotOk) {
  const fs::path out = reportedBatch("report_page");
  const std::string html = readAll(out / "report.html");
  // The batch file as it was run, escaped (its braces and quotes as text, not markup).
  EXPECT_NE(html.find("{ name: sink, alternatives: { fine: { stages.sink.params.throw_at: -1 }"), std::string::npos);
  // The summary: a header and a row per variant, with summary.csv's own fields.
  const std::string table = html.substr(html.find("<table class=\"sortable\" id=\"summary\">"));
  EXPECT_EQ(occurrences(table.substr(0, table.find("</table>")), "<tr>"), 5);  // header + 4 variants
  EXPECT_NE(table.find("<th title=\"sort by this column\">sink.frames_seen.median</th>"), std::string::npos);
  // Every plot inline: the box plots and the heat map of the one metric, nothing loaded.
  EXPECT_EQ(occurrences(html, "<svg"), 2);
  EXPECT_EQ(occurrences(html, "src="), 0);
  EXPECT_EQ(occurrences(html, "href=\"http"), 0);
  // The four runs of `fails` with their reason and the end of their log.
  const std::string failed = html.substr(html.find("<table id=\"failed\">"));
  EXPECT_EQ(occurrences(failed.substr(0, failed.find("</table>")), "<tr>"), 5);  // header + 4 runs
  EXPECT_EQ(occurrences(failed, "boom at frame 5"), 4) << failed;  // each run's reason
  // Names are text, not markup: the alternative "fails & <b>" escaped wherever it is shown.
  EXPECT_EQ(occurrences(html, "<b>"), 0);
  EXPECT_EQ(occurrences(failed, "<td>fails &amp; &lt;b&gt;</td>"), 4);
  EXPECT_NE(html.find("&quot;fails &amp; &lt;b&gt;&quot;: { stages.sink.params.throw_at: 5 }"), std::string::npos);
  // The log of a run not ok: its last 15 lines (6 to 20), under the run's reason; empty logs are left out.
  EXPECT_EQ(occurrences(failed, "the end of its log"), 1);
  EXPECT_EQ(occurrences(failed, ": line 5\n"), 0);
  EXPECT_EQ(occurrences(failed, ": line 6\n"), 1);
  EXPECT_EQ(occurrences(failed, ": line 20\n"), 1);
}

TEST(BatchReport, AFolderThatIsNotABatchsOutputIsRefusedNamingTheFile) {
  const fs::path dir = freshFolder("report_not_a_batch");
  try {
    rhecs::app::batchReportHtml(dir.string());
    ADD_FAILURE() << "no error";
  } catch (const rhecs::app::ReportInputError& e) {
    EXPECT_NE(std::string(e.what()).find((dir / "batch.yaml").string() + ": no such file"), std::string::npos) << e.what();
  }
  std::ofstream(dir / "batch.yaml") << "base: b.yaml\nmetrics: [sink.frames_seen]\noutput: out\n";
  std::ofstream(dir / "results.csv") << "not,a,results,file\n";
  try {
    rhecs::app::batchReportHtml(dir.string());
    ADD_FAILURE() << "no error";
  } catch (const rhecs::app::ReportInputError& e) {
    EXPECT_NE(std::string(e.what()).find("results.csv"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not a results.csv of this batch"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir / "report.html"));
}

TEST(BatchReport, OpensInAHeadlessChromiumWithNoConsoleErrors) {
  // Debian's chromium (.ci/deps installs it), headless: the page's DOM as the browser built it,
  // and the browser's console lines (each an "INFO:CONSOLE" line with --enable-logging=stderr).
  const fs::path out = reportedBatch("report_browser");
  auto open = [&](const fs::path& page, std::string& dom) {
    const fs::path dom_file = out / "dom.html", log_file = out / "browser.log";
    const std::string command = "chromium --headless --no-sandbox --disable-gpu --enable-logging=stderr --v=0 --dump-dom 'file://" +
                                page.string() + "' > '" + dom_file.string() + "' 2> '" + log_file.string() + "'";
    EXPECT_EQ(std::system(command.c_str()), 0) << command << "\n" << readAll(log_file);
    dom = readAll(dom_file);
    return occurrences(readAll(log_file), ":CONSOLE");
  };
  std::string dom;
  EXPECT_EQ(open(out / "report.html", dom), 0) << readAll(out / "browser.log");
  EXPECT_NE(dom.find("<table class=\"sortable\" id=\"summary\">"), std::string::npos);
  EXPECT_EQ(occurrences(dom, "<svg"), 2);
  // The probe sees a page's console errors: a script that fails reports one.
  std::ofstream(out / "broken.html") << "<html><body><script>notDefined();</script></body></html>";
  EXPECT_EQ(open(out / "broken.html", dom), 1);
}
