#include "batch/batch.hpp"

#include <yaml-cpp/yaml.h>

#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/parallel_pipeline.h>
#include <oneapi/tbb/task_arena.h>

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "rhecs/engine/engine.hpp"
#include "rhecs/engine/happens_before.hpp"
#include "rhecs/engine/output_file.hpp"
#include "rhecs/engine/stats.hpp"
#include "rhecs/text_file.hpp"
#include "rhecs/yaml_document.hpp"

namespace rhecs {

namespace {

namespace fs = std::filesystem;

SourceLoc locOf(const YAML::Mark& m, const std::string& file) {
  return m.line < 0 ? SourceLoc{file, 0, 0} : SourceLoc{file, m.line + 1, m.column + 1};
}
SourceLoc locOf(const YAML::Node& n, const std::string& file) { return locOf(n.Mark(), file); }

/// A YAML value as the text an override takes (flow style for lists and maps).
std::string yamlText(const YAML::Node& n) {
  if (n.IsScalar()) return n.Scalar();
  YAML::Emitter e;
  e << YAML::Flow << n;
  return e.c_str();
}

std::string csvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

}  // namespace

std::vector<std::string> csvSplit(const std::string& line) {
  std::vector<std::string> out(1);
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') out.back() += '"', ++i;
      else if (c == '"') quoted = false;
      else out.back() += c;
    } else if (c == '"') quoted = true;
    else if (c == ',') out.emplace_back();
    else out.back() += c;
  }
  return out;
}

namespace {

std::string number(double v, int digits = 8) {
  if (std::isnan(v)) return "";
  std::ostringstream o;
  o.precision(digits);
  o << v;
  return o.str();
}

/// The keys of stats.KEY and stats.STAGE.KEY (metricOf).
const std::set<std::string> kRunStats = {"frames", "wall_s", "frames_per_s", "dropped_frames"};
const std::set<std::string> kStageStats = {"frames", "mean_us", "p50_us", "p99_us", "max_us", "busy_s"};

}  // namespace

namespace {

/// Reads a batch file's YAML into a BatchSpec, every problem with its place in the file.
class BatchFileParser {
 public:
  BatchFileParser(const std::string& path, std::size_t max_runs, std::vector<Diagnostic>& errors)
      : path_(path), dir_(fs::path(path).parent_path()), max_runs_(max_runs), errors_(errors) {}

  BatchSpec parse(const YAML::Node& root) {
    BatchSpec spec;
    spec.file = path_;
    for (const auto& kv : root)
      if (!std::set<std::string>{"base", "vary", "repeat", "metrics", "output", "references"}.count(kv.first.as<std::string>()))
        error(kv.first, "unknown key '" + kv.first.as<std::string>() + "' (valid: base, vary, repeat, metrics, output, references)");
    spec.base = resolvedPath(root, "base");
    spec.output = resolvedPath(root, "output");
    if (!root["output"]) error(SourceLoc{path_, 1, 1}, "missing 'output'");
    if (const YAML::Node vary = root["vary"]; vary && !vary.IsSequence()) error(vary, "'vary' must be a list of axes");
    else if (vary)
      for (const YAML::Node& a : vary) axis(a, spec);
    checkBases(root, spec);
    if (const YAML::Node r = root["repeat"]) repeat(r, spec);
    if (errors_.empty()) runCount(spec);
    metrics(root["metrics"], spec);
    if (const YAML::Node r = root["references"]) references(r, spec);
    return spec;
  }

 private:
  SourceLoc at(const YAML::Node& n) const { return locOf(n, path_); }
  void error(const SourceLoc& l, std::string m) { errors_.push_back({l, std::move(m)}); }
  void error(const YAML::Node& n, std::string m) { error(at(n), std::move(m)); }

  /// `key`, a path relative to the batch file; empty when absent or not a path (an error then).
  std::string resolvedPath(const YAML::Node& map, const char* key) {
    const YAML::Node n = map[key];
    if (!n) return "";
    if (!n.IsScalar() || n.Scalar().empty()) return error(n, std::string("'") + key + "' must be a path"), "";
    return (dir_ / n.Scalar()).lexically_normal().string();
  }

  void axis(const YAML::Node& a, BatchSpec& spec) {
    BatchAxis axis;
    axis.loc = at(a);
    if (!a.IsMap() || !a["name"] || !a["name"].IsScalar())
      return error(axis.loc, "an axis needs 'name' and either 'alternatives' or 'path' with 'values' or 'range'");
    axis.name = a["name"].Scalar();
    for (const auto& kv : a)
      if (!std::set<std::string>{"name", "alternatives", "path", "values", "range"}.count(kv.first.as<std::string>()))
        error(kv.first, "unknown key '" + kv.first.as<std::string>() + "' in axis '" + axis.name +
                            "' (valid: name, alternatives, path, values, range)");
    bool ok = false;
    if (a["values"] && a["range"]) error(axis.loc, "axis '" + axis.name + "' has both 'values' and 'range': give one of them");
    else if (const YAML::Node alts = a["alternatives"]) ok = alternatives(alts, axis);
    else if (const YAML::Node p = a["path"]; p && p.IsScalar()) ok = sweep(a, p.Scalar(), axis);
    else error(axis.loc, "axis '" + axis.name + "' needs 'alternatives', or 'path' with 'values' or 'range'");
    if (!ok || !distinctLabels(a, axis)) return;
    for (const BatchAxis& other : spec.axes)
      if (other.name == axis.name) error(axis.loc, "two axes are named '" + axis.name + "'");
    spec.axes.push_back(std::move(axis));
  }

  /// Two choices of an axis with one label would be one variant in results.csv: an error at the second.
  bool distinctLabels(const YAML::Node& a, const BatchAxis& axis) {
    const YAML::Node choices = a["alternatives"] ? a["alternatives"] : a["values"] ? a["values"] : a["range"];
    std::vector<YAML::Node> nodes;
    if (choices.IsMap())
      for (const auto& kv : choices) nodes.push_back(kv.first);
    else if (a["values"])
      for (const YAML::Node& v : choices) nodes.push_back(v);
    std::set<std::string> seen;
    for (std::size_t c = 0; c < axis.labels.size(); ++c)
      if (!seen.insert(axis.labels[c]).second) {
        error(c < nodes.size() ? at(nodes[c]) : at(choices), "axis '" + axis.name + "' has '" + axis.labels[c] +
                                                                 "' twice: each choice of an axis needs a label of its own");
        return false;
      }
    return true;
  }

  /// label: { base: FILE (optional), path: value, ... } for each alternative.
  bool alternatives(const YAML::Node& alts, BatchAxis& axis) {
    if (!alts.IsMap() || alts.size() == 0)
      return error(alts, "'alternatives' must map each label to its overrides { path: value, ... }"), false;
    for (const auto& kv : alts) {
      if (!kv.second.IsMap()) {
        error(kv.second, "alternative '" + kv.first.as<std::string>() + "' must be a map { path: value, ... }");
        continue;
      }
      axis.labels.push_back(kv.first.as<std::string>());
      axis.bases.push_back(resolvedPath(kv.second, "base"));
      axis.overrides.emplace_back();
      for (const auto& o : kv.second)
        if (o.first.as<std::string>() != "base") axis.overrides.back().push_back(o.first.as<std::string>() + "=" + yamlText(o.second));
    }
    return true;
  }

  /// path: P with values: [..] or range: [from, to, step].
  bool sweep(const YAML::Node& a, const std::string& path, BatchAxis& axis) {
    const YAML::Node values = a["values"], range = a["range"];
    if (values && values.IsSequence() && values.size() > 0) {
      for (const YAML::Node& v : values) axis.labels.push_back(yamlText(v));
    } else if (range && range.IsSequence() && range.size() == 3) {
      double from = 0, to = 0, step = 0;
      try {
        from = range[0].as<double>(), to = range[1].as<double>(), step = range[2].as<double>();
      } catch (const YAML::Exception&) {
        return error(range, "'range' is [from, to, step], three numbers"), false;
      }
      if (!std::isfinite(from) || !std::isfinite(to) || !std::isfinite(step))
        return error(range, "'range' is [from, to, step], three finite numbers (not .nan or .inf)"), false;
      if (!(step > 0) || to < from || (to - from) / step > 10000)
        return error(range, "'range' needs step > 0, to ≥ from and at most 10000 values"), false;
      for (int i = 0; from + i * step <= to + 1e-9 * step; ++i) axis.labels.push_back(number(from + i * step));
    } else {
      return error(axis.loc, "axis '" + axis.name + "' needs 'values' (a non-empty list) or 'range' [from, to, step]"), false;
    }
    for (const std::string& v : axis.labels) axis.overrides.push_back({path + "=" + v}), axis.bases.emplace_back();
    return true;
  }

  /// Every run has a base: the top-level one, or its alternative's own; one axis at most names them.
  void checkBases(const YAML::Node& root, const BatchSpec& spec) {
    const BatchAxis* naming = nullptr;
    for (const BatchAxis& axis : spec.axes) {
      if (std::all_of(axis.bases.begin(), axis.bases.end(), [](const std::string& b) { return b.empty(); })) continue;
      if (naming) error(axis.loc, "only one axis may name a base per alternative (axis '" + naming->name + "' does)");
      else naming = &axis;
    }
    const bool all_named =
        naming && std::none_of(naming->bases.begin(), naming->bases.end(), [](const std::string& b) { return b.empty(); });
    if (!root["base"] && !all_named)
      error(SourceLoc{path_, 1, 1}, "missing 'base' (the pipeline every run starts from, unless each alternative of an axis names its own)");
  }

  void repeat(const YAML::Node& r, BatchSpec& spec) {
    spec.repeat_loc = at(r);
    if (!r.IsMap() || !r["path"] || !r["path"].IsScalar() || !(r["seeds"] || r["count"]))
      return error(spec.repeat_loc, "'repeat' is { path: resources.NAME.params.seed, seeds: [..] } or { path: ..., count: N }");
    spec.seed_path = r["path"].Scalar();
    try {
      if (r["seeds"]) spec.seeds = r["seeds"].as<std::vector<std::int64_t>>();
      else if (const std::int64_t n = r["count"].as<std::int64_t>(); n < 1)
        return error(r["count"], "'count' must be a whole number >= 1, not " + r["count"].Scalar());
      else if (static_cast<std::uint64_t>(n) > max_runs_)
        return error(r["count"], "'count: " + r["count"].Scalar() + "' makes more than " + std::to_string(max_runs_) +
                                     " runs (at most " + std::to_string(max_runs_) + "; --max-runs N allows more)");
      else
        for (std::int64_t s = 1; s <= n; ++s) spec.seeds.push_back(s);
    } catch (const YAML::Exception&) {
      return error(spec.repeat_loc, "'seeds' must be a list of whole numbers, 'count' a whole number >= 1");
    }
    if (spec.seeds.empty()) error(spec.repeat_loc, "'repeat' gives no seeds");
  }

  /// The number of runs, counted before anything is expanded: more than max_runs_ is an error at
  /// the axis (or the repeat) that takes the count past it.
  void runCount(const BatchSpec& spec) {
    std::size_t runs = 1;
    auto grow = [&](std::size_t choices, const SourceLoc& where, const std::string& what) {
      if (choices == 0 || runs <= max_runs_ / choices) return runs *= choices, true;
      error(where, what + " takes the batch past " + std::to_string(max_runs_) + " runs (" + std::to_string(runs) + " × " +
                       std::to_string(choices) + "; at most " + std::to_string(max_runs_) + ", --max-runs N allows more)");
      return false;
    };
    for (const BatchAxis& axis : spec.axes)
      if (!grow(axis.labels.size(), axis.loc, "axis '" + axis.name + "' (" + std::to_string(axis.labels.size()) + " choices)")) return;
    if (!spec.seeds.empty()) grow(spec.seeds.size(), spec.repeat_loc, "'repeat' (" + std::to_string(spec.seeds.size()) + " seeds)");
  }

  void metrics(const YAML::Node& m, BatchSpec& spec) {
    if (!m || !m.IsSequence() || m.size() == 0)
      return error(m ? at(m) : SourceLoc{path_, 1, 1}, "'metrics' must list the summary values to collect, e.g. [errors.reach_error_mm]");
    for (const YAML::Node& x : m) {
      if (!x.IsScalar() || x.Scalar().find('.') == std::string::npos) {
        error(x, "a metric is STAGE.KEY, stats.KEY or stats.STAGE.KEY");
        continue;
      }
      if (const std::string bad = unknownStatsMetric(x.Scalar()); !bad.empty()) error(x, bad);
      spec.metrics.push_back(x.Scalar()), spec.metric_locs.push_back(at(x));
    }
  }

  /// references: { METRIC: [{ value: V, label: L }, ...] }, each METRIC one of `metrics`.
  void references(const YAML::Node& r, BatchSpec& spec) {
    const std::string form = "'references' maps a metric to the figures drawn across its plots, e.g. "
                             "{ errors.reach_error_mm: [{ value: 4, label: \"paper, centre\" }] }";
    if (!r.IsMap()) return error(r, form);
    for (const auto& kv : r) {
      const std::string metric = kv.first.Scalar();
      const auto m = std::find(spec.metrics.begin(), spec.metrics.end(), metric);
      if (m == spec.metrics.end()) {
        error(kv.first, "reference for '" + metric + "', which is not one of 'metrics'");
        continue;
      }
      if (!kv.second.IsSequence()) {
        error(kv.second, form);
        continue;
      }
      for (const YAML::Node& x : kv.second) {
        double value = 0;
        if (!x.IsMap() || !x["value"] || !x["label"] || x.size() != 2 || !YAML::convert<double>::decode(x["value"], value) ||
            !std::isfinite(value) || !x["label"].IsScalar()) {
          error(x, "a reference is { value: NUMBER, label: TEXT }");
          continue;
        }
        spec.references.push_back({static_cast<std::size_t>(m - spec.metrics.begin()), value, x["label"].Scalar()});
      }
    }
  }

  /// What is wrong with a stats.KEY or stats.STAGE.KEY metric that metricOf does not know; empty if fine.
  static std::string unknownStatsMetric(const std::string& m) {
    if (m.rfind("stats.", 0) != 0) return "";
    const std::string rest = m.substr(6);
    const auto dot = rest.find('.');
    if (dot == std::string::npos)
      return kRunStats.count(rest) ? "" : "unknown metric '" + m + "' (valid: stats.frames, stats.wall_s, stats.frames_per_s, "
                                                                 "stats.dropped_frames, stats.STAGE.KEY, STAGE.KEY)";
    return kStageStats.count(rest.substr(dot + 1)) ? "" : "unknown metric '" + m + "' (valid for stats.STAGE.KEY: frames, mean_us, "
                                                                                  "p50_us, p99_us, max_us, busy_s)";
  }

  std::string path_;
  fs::path dir_;
  std::size_t max_runs_;
  std::vector<Diagnostic>& errors_;
};

}  // namespace

BatchLoad loadBatchFile(const std::string& path, std::size_t max_runs) {
  const TextFile file = readTextFile(path);
  if (file.ok()) return loadBatchText(file.text, path, max_runs);
  BatchLoad out;
  Diagnostic d;  // built field by field: GCC 12 misreads the nested braces (-Wmaybe-uninitialized)
  d.loc.file = path;
  d.message = "cannot load the batch file: " + file.error;
  out.errors.push_back(std::move(d));
  return out;
}

BatchLoad loadBatchText(const std::string& yaml_text, const std::string& path, std::size_t max_runs) {
  BatchLoad out;
  auto error = [&](const SourceLoc& l, std::string m) { out.errors.push_back({l, std::move(m)}); };
  YAML::Node root;
  try {
    const YamlDocument doc = loadYamlDocument(yaml_text);
    if (doc.after != YamlDocument::After::Nothing) {
      error(locOf(doc.where, path), doc.after == YamlDocument::After::Document
                                        ? "a batch file holds one YAML document; a second one begins here (after '---')"
                                        : "not valid YAML: no value can begin here (a ',' outside [ ] and { }?)");
      return out;
    }
    root = doc.root;
  } catch (const YAML::Exception& e) {
    error({path, e.mark.line >= 0 ? e.mark.line + 1 : 0, e.mark.column >= 0 ? e.mark.column + 1 : 0}, "not valid YAML: " + e.msg);
    return out;
  }
  if (!root.IsMap()) {
    error(locOf(root, path), "a batch file is a map with base, vary, repeat, metrics, output");
    return out;
  }
  BatchSpec spec = BatchFileParser(path, max_runs, out.errors).parse(root);
  if (out.errors.empty()) out.spec = std::move(spec);
  return out;
}

std::string BatchRun::key() const {
  std::string k;
  for (const std::string& l : labels) k += l + "|";
  return k + (seed ? std::to_string(*seed) : "");
}

namespace {

bool namesBases(const BatchAxis& axis) {
  return std::any_of(axis.bases.begin(), axis.bases.end(), [](const std::string& b) { return !b.empty(); });
}

/// The base a choice's runs load: its own, or the batch's.
const std::string& baseOf(const BatchSpec& spec, const BatchAxis& axis, std::size_t choice) {
  return axis.bases[choice].empty() ? spec.base : axis.bases[choice];
}

/// Every pipeline file the runs load, each once, in the order of the batch file.
std::vector<std::string> basesInUse(const BatchSpec& spec) {
  for (const BatchAxis& axis : spec.axes)
    if (namesBases(axis)) {  // one axis at most (loadBatchFile checks)
      std::vector<std::string> out;
      for (std::size_t c = 0; c < axis.labels.size(); ++c)
        if (std::find(out.begin(), out.end(), baseOf(spec, axis, c)) == out.end()) out.push_back(baseOf(spec, axis, c));
      return out;
    }
  return {spec.base};
}

/// The stage a metric reads: STAGE of STAGE.KEY and of stats.STAGE.KEY; empty for stats.KEY.
std::string stageOfMetric(const std::string& metric) {
  const auto dot = metric.find('.');
  if (metric.substr(0, dot) != "stats") return metric.substr(0, dot);
  const std::string rest = metric.substr(dot + 1);
  return rest.find('.') == std::string::npos ? "" : rest.substr(0, rest.find('.'));
}

/// Each metric whose stage is a stage of no base the runs load, at the metric.
std::vector<Diagnostic> metricProblems(const BatchSpec& spec, const Registry& registry, const std::vector<std::string>& bases) {
  std::set<std::string> stages;
  for (const std::string& b : bases)
    if (const PipelineLoad l = loadPipelineFile(b, registry); l.ok())
      for (const PipelineStage& st : l.pipeline->stages) stages.insert(st.name);
  std::string names;
  for (const std::string& n : stages) names += (names.empty() ? "" : ", ") + n;
  std::vector<Diagnostic> out;
  for (std::size_t m = 0; m < spec.metrics.size(); ++m)
    if (const std::string stage = stageOfMetric(spec.metrics[m]); !stage.empty() && !stages.count(stage))
      out.push_back({spec.metric_locs[m], "metric '" + spec.metrics[m] + "': no stage '" + stage + "' in the base pipeline" +
                                              (bases.size() > 1 ? "s" : "") + " (stages: " + names + ")"});
  return out;
}

}  // namespace

std::vector<BatchRun> expandBatch(const BatchSpec& spec) {
  std::vector<BatchRun> runs(1);
  runs[0].base = spec.base;
  for (const BatchAxis& axis : spec.axes) {
    std::vector<BatchRun> next;
    for (const BatchRun& r : runs)
      for (std::size_t c = 0; c < axis.labels.size(); ++c) {
        BatchRun n = r;
        n.labels.push_back(axis.labels[c]);
        if (!axis.bases[c].empty()) n.base = axis.bases[c];
        n.overrides.insert(n.overrides.end(), axis.overrides[c].begin(), axis.overrides[c].end());
        next.push_back(std::move(n));
      }
    runs = std::move(next);
  }
  if (!spec.seeds.empty()) {
    std::vector<BatchRun> seeded;
    for (const BatchRun& r : runs)
      for (std::int64_t s : spec.seeds) {
        BatchRun n = r;
        n.seed = s;
        n.overrides.push_back(spec.seed_path + "=" + std::to_string(s));
        seeded.push_back(std::move(n));
      }
    runs = std::move(seeded);
  }
  for (std::size_t i = 0; i < runs.size(); ++i) runs[i].index = i;
  return runs;
}

std::vector<Diagnostic> checkBatch(const BatchSpec& spec, const Registry& registry) {
  std::vector<Diagnostic> out;
  std::set<std::string> seen;  // a problem that several choices share, once
  auto report = [&](const SourceLoc& at, const std::string& who, const PipelineLoad& l) {
    for (const Diagnostic& d : l.errors)
      if (seen.insert(d.str()).second) out.push_back({at, who + d.str()});
  };
  auto choice = [](const BatchAxis& axis, std::size_t c, const std::string& with = "") {
    return "axis '" + axis.name + "', choice '" + axis.labels[c] + "'" + (with.empty() ? "" : " with " + with) + ": ";
  };
  // Each base as it is first: the top-level one's problems at their own place, an alternative's
  // own at its axis; a broken file is reported once, not once per choice.
  const std::vector<std::string> bases = basesInUse(spec);
  if (std::find(bases.begin(), bases.end(), spec.base) != bases.end())
    for (const Diagnostic& d : loadPipelineFile(spec.base, registry).errors) out.push_back(d);
  for (const BatchAxis& axis : spec.axes)
    for (std::size_t c = 0; c < axis.labels.size(); ++c)
      if (!axis.bases[c].empty()) report(axis.loc, choice(axis, c), loadPipelineFile(axis.bases[c], registry));
  if (!out.empty()) return out;
  // Each axis choice with the seed override, against every base its runs load: a problem names
  // its axis and label (and the base, where there are several).
  std::vector<std::string> seed;
  if (!spec.seeds.empty()) seed.push_back(spec.seed_path + "=" + std::to_string(spec.seeds.front()));
  for (const BatchAxis& axis : spec.axes)
    for (std::size_t c = 0; c < axis.labels.size(); ++c) {
      std::vector<std::string> o = axis.overrides[c];
      o.insert(o.end(), seed.begin(), seed.end());
      if (namesBases(axis)) report(axis.loc, choice(axis, c), loadPipelineFile(baseOf(spec, axis, c), registry, o));
      else
        for (const std::string& b : bases) report(axis.loc, choice(axis, c, bases.size() > 1 ? b : ""), loadPipelineFile(b, registry, o));
    }
  if (spec.axes.empty() && !seed.empty()) report(spec.repeat_loc, "repeat: ", loadPipelineFile(spec.base, registry, seed));
  if (out.empty()) out = metricProblems(spec, registry, bases);
  return out;
}

double metricOf(const RunResult& r, const std::string& metric) {
  const auto dot = metric.find('.');
  const std::string head = metric.substr(0, dot), rest = metric.substr(dot + 1);
  if (head == "stats") {
    const RunStats& s = r.stats;
    if (rest == "frames") return static_cast<double>(s.frames);
    if (rest == "wall_s") return s.wall_s;
    if (rest == "frames_per_s") return s.frames_per_s;
    if (rest == "dropped_frames") return static_cast<double>(s.dropped_frames);
    const auto d2 = rest.find('.');
    if (d2 == std::string::npos) return NAN;
    const std::string stage = rest.substr(0, d2), key = rest.substr(d2 + 1);
    for (const StageStats& st : s.stages)
      if (st.name == stage) {
        if (key == "frames") return static_cast<double>(st.frames);
        if (key == "mean_us") return st.mean_us;
        if (key == "p50_us") return st.p50_us;
        if (key == "p99_us") return st.p99_us;
        if (key == "max_us") return st.max_us;
        if (key == "busy_s") return st.busy_s;
      }
    return NAN;
  }
  for (const StageStats& st : r.stats.stages)
    if (st.name == head)
      for (const auto& [k, v] : st.summary)
        if (k == rest) return v;
  return NAN;
}

std::string batchLogPath(const BatchSpec& spec, const BatchRun& run) {
  char name[32];
  std::snprintf(name, sizeof name, "run-%04zu.log", run.index);
  return (fs::path(spec.output) / "logs" / name).string();
}

namespace {

BatchResult runOneUnguarded(const BatchSpec& spec, const BatchRun& run, const Registry& registry, const BatchOptions& options) {
  BatchResult out;
  out.run = run;
  out.metrics.assign(spec.metrics.size(), NAN);
  const auto t0 = std::chrono::steady_clock::now();
  // A log per run: the lines of runs in parallel do not interleave, and each run's can be read
  // on its own afterwards.
  const std::string log_path = batchLogPath(spec, run);
  fs::create_directories(fs::path(log_path).parent_path());
  const std::shared_ptr<LogSink> log = fileLogSink(log_path);
  const PipelineLoad l = loadPipelineFile(run.base, registry, run.overrides);
  if (!l.ok()) {
    out.status = "invalid", out.error = l.errors.empty() ? "does not load" : l.errors.front().str();
    for (const Diagnostic& d : l.errors) Logger(log, options.log_level, "batch").error(d.str());
    return out;
  }
  Engine engine(*l.pipeline, EngineOptions{log, options.log_level});
  const RunResult r = engine.run(options.stop_request, options.abort_request);
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  switch (r.status) {
    case RunStatus::Completed: out.status = "ok"; break;
    case RunStatus::TaskFailed: out.status = "task failed", out.error = r.error; break;
    case RunStatus::Failed: out.status = "failed", out.error = r.error; break;
    case RunStatus::Interrupted: out.status = "interrupted"; break;
  }
  for (std::size_t i = 0; i < spec.metrics.size(); ++i) out.metrics[i] = metricOf(r, spec.metrics[i]);
  return out;
}

}  // namespace

BatchResult runBatchOne(const BatchSpec& spec, const BatchRun& run, const Registry& registry, const BatchOptions& options) {
  try {
    return runOneUnguarded(spec, run, registry, options);
  } catch (const std::exception& e) {  // its log file, say: the run is recorded as failed, the batch goes on
    BatchResult r;
    r.run = run, r.status = "failed", r.error = e.what(), r.metrics.assign(spec.metrics.size(), NAN);
    return r;
  }
}

namespace {

std::string resultsHeader(const BatchSpec& spec) {
  std::string h = "run";
  for (const BatchAxis& a : spec.axes) h += "," + csvField(a.name);
  h += ",seed";
  for (const std::string& m : spec.metrics) h += "," + csvField(m);
  return h + ",status,error,wall_s";
}

/// `digits`: significant digits of the metrics (results.csv's 8; 17, every bit of a double, for
/// a result on its way from another process).
std::string resultsRow(const BatchResult& r, int digits = 8) {
  std::string row = std::to_string(r.run.index);
  for (const std::string& l : r.run.labels) row += "," + csvField(l);
  row += "," + (r.run.seed ? std::to_string(*r.run.seed) : std::string());
  for (double m : r.metrics) row += "," + number(m, digits);
  std::string error = r.error;  // a row is one line: results.csv is read a line at a time
  std::replace(error.begin(), error.end(), '\n', ' ');
  return row + "," + r.status + "," + csvField(error) + "," + number(r.wall_s);
}

/// results.csv as a run appends to it: each row whole, in one write, fsync'ed before it counts.
class RowAppender {
 public:
  explicit RowAppender(const std::string& path) : path_(path), fd_(::open(path.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC)) {
    if (fd_ < 0) throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
  }
  ~RowAppender() { ::close(fd_); }
  RowAppender(const RowAppender&) = delete;
  RowAppender& operator=(const RowAppender&) = delete;
  void append(const std::string& row) {
    if (!writeAll(fd_, row + "\n") || ::fsync(fd_) != 0) throw std::runtime_error("cannot write " + path_ + ": " + std::strerror(errno));
  }

 private:
  std::string path_;
  int fd_;
};

/// A results.csv as read: its runs by key, and the last line when it was cut short.
struct ResultsFile {
  std::string header;
  std::vector<std::string> rows;  ///< the complete rows, as they are
  std::map<std::string, BatchResult> results;
  std::size_t cut_line = 0;  ///< the line number of a last row cut short (no newline, or too few fields); 0: none
  bool ends_whole = true;    ///< its last line ends with a newline
};

BatchInputError inputError(const std::string& path, std::size_t line, const std::string& what) {
  return BatchInputError(path + (line ? ":" + std::to_string(line) : "") + ": " + what);
}

/// A field as a number: the whole of it, or an error naming the file, the line and the column.
double numberField(const std::string& text, const std::string& path, std::size_t line, const std::string& column) {
  if (text.empty()) return NAN;
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(text.c_str(), &end);
  if (end != text.c_str() + text.size() || errno == ERANGE || std::isspace(static_cast<unsigned char>(text[0])))
    throw inputError(path, line, "column '" + column + "': '" + text + "' is not a number");
  return v;
}

std::int64_t wholeField(const std::string& text, const std::string& path, std::size_t line, const std::string& column) {
  std::int64_t v = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (text.empty() || ec != std::errc() || end != text.data() + text.size() || (column == "run" && v < 0))
    throw inputError(path, line, "column '" + column + "': '" + text + "' is not a whole number");
  return v;
}

/// One row of results.csv (its fields already split, as many as the header's).
BatchResult parseRow(const std::vector<std::string>& f, const std::vector<std::string>& columns, const std::string& path, std::size_t line,
                     std::size_t axes, std::size_t metrics, bool interrupted_too = false) {
  BatchResult r;
  r.run.index = static_cast<std::size_t>(wholeField(f[0], path, line, columns[0]));
  r.run.labels.assign(f.begin() + 1, f.begin() + 1 + static_cast<long>(axes));
  if (!f[1 + axes].empty()) r.run.seed = wholeField(f[1 + axes], path, line, columns[1 + axes]);
  for (std::size_t m = 0; m < metrics; ++m) r.metrics.push_back(numberField(f[2 + axes + m], path, line, columns[2 + axes + m]));
  r.status = f[2 + axes + metrics], r.error = f[3 + axes + metrics];
  if (!std::set<std::string>{"ok", "task failed", "failed", "invalid"}.count(r.status) && !(interrupted_too && r.status == "interrupted"))
    throw inputError(path, line, "column 'status': '" + r.status + "' is not a status (valid: ok, task failed, failed, invalid)");
  const double wall = numberField(f[4 + axes + metrics], path, line, columns[4 + axes + metrics]);
  r.wall_s = std::isnan(wall) ? 0 : wall;
  return r;
}

/// The text of a results.csv of this batch; throws naming the file when it is not one.
std::string resultsText(const BatchSpec& spec, const std::string& path) {
  // A results.csv grows with the batch: no size limit but the machine's.
  const TextFile file = readTextFile(path, std::numeric_limits<std::size_t>::max());
  if (!file.ok()) throw inputError(path, 0, file.error + ": a results.csv is needed");
  const std::string& s = file.text;
  if (s.empty()) throw inputError(path, 0, "empty (not even the header line): not a results.csv");
  if (s.substr(0, s.find('\n')) != resultsHeader(spec))
    throw inputError(path, 1, "not a results.csv of this batch (its header differs; expected '" + resultsHeader(spec) +
                                  "'): move it away, or give this batch's file");
  return s;
}

/// Reads a results.csv of this batch. A last row cut short (a stop mid-write) is left out and
/// noted in cut_line; any other row that is not one is an error naming its line.
ResultsFile readResults(const BatchSpec& spec, const std::string& path) {
  const std::string text = resultsText(spec, path);
  ResultsFile out;
  std::vector<std::string> lines;
  for (std::size_t at = 0; at < text.size();) {
    const std::size_t nl = text.find('\n', at);
    lines.push_back(text.substr(at, nl == std::string::npos ? std::string::npos : nl - at));
    at = nl == std::string::npos ? text.size() : nl + 1;
  }
  const bool ends_whole = out.ends_whole = text.back() == '\n';
  out.header = lines[0];
  const std::vector<std::string> columns = csvSplit(out.header);
  const std::size_t axes = spec.axes.size(), metrics = spec.metrics.size();
  for (std::size_t i = 1; i < lines.size(); ++i) {
    const std::vector<std::string> f = csvSplit(lines[i]);
    const bool last = i + 1 == lines.size();
    if (last && (!ends_whole || f.size() < columns.size())) {
      out.cut_line = i + 1;
      break;
    }
    if (f.size() != columns.size())
      throw inputError(path, i + 1, "a row of " + std::to_string(f.size()) + " fields, the header has " + std::to_string(columns.size()));
    BatchResult r = parseRow(f, columns, path, i + 1, axes, metrics);
    out.rows.push_back(lines[i]);
    out.results[r.run.key()] = std::move(r);
  }
  return out;
}

struct VariantStats {
  std::vector<std::string> labels;
  int runs = 0, ok = 0;
  std::vector<std::vector<double>> values;  // per metric, over the measured runs (ok or task failed)
};

std::vector<VariantStats> summarize(const BatchSpec& spec, const std::vector<BatchResult>& results) {
  std::vector<VariantStats> out;
  std::map<std::vector<std::string>, std::size_t> at;
  for (const BatchResult& r : results) {
    auto [it, added] = at.try_emplace(r.run.labels, out.size());
    if (added) out.push_back({r.run.labels, 0, 0, std::vector<std::vector<double>>(spec.metrics.size())});
    VariantStats& v = out[it->second];
    ++v.runs;
    v.ok += r.status == "ok";
    if (!r.measured()) continue;
    for (std::size_t m = 0; m < spec.metrics.size(); ++m)
      if (!std::isnan(r.metrics[m])) v.values[m].push_back(r.metrics[m]);
  }
  return out;
}

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? NAN : s / static_cast<double>(v.size());
}
double stddev(const std::vector<double>& v) {
  if (v.size() < 2) return NAN;
  const double m = mean(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

}  // namespace

namespace {

/// The combinations of this shard that results.csv does not have yet.
std::vector<BatchRun> runsToDo(const BatchSpec& spec, const BatchOptions& options, const std::map<std::string, BatchResult>& done) {
  std::vector<BatchRun> todo;
  for (const BatchRun& r : expandBatch(spec))
    if (static_cast<int>(r.index % static_cast<std::size_t>(options.shard_count)) == options.shard_index && !done.count(r.key()))
      todo.push_back(r);
  return todo;
}

bool stopRequested(const BatchOptions& options) { return options.stop_request && options.stop_request->load(); }

/// run(0) ... run(n - 1), jobs at a time, on a oneTBB arena of their own.
void inParallel(std::size_t n, int jobs_at_a_time, const BatchOptions& options, const std::function<void(std::size_t)>& run) {
  const std::size_t jobs = static_cast<std::size_t>(std::max(1, jobs_at_a_time));
  // One thread more than runs: the engine's realtime source waits inside its graph's input node
  // for room in the graph, and with each run's own thread isolated in its run, a thread that is
  // in no run must be there to take the rest of that run's frame. More jobs than cores is fine
  // (runs that wait on a realtime clock): the pool grows past a thread per core while the batch runs.
  const tbb::global_control threads(tbb::global_control::max_allowed_parallelism,
                                    std::max(jobs + 1, tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism)));
  tbb::task_arena arena(static_cast<int>(jobs + 1));
  std::size_t next = 0;
  const char before = 0, after = 0;  // for ThreadSanitizer (happens_before.hpp): this thread → runs → this thread
  happensBefore(&before);
  arena.execute([&] {
    tbb::parallel_pipeline(
        jobs,  // runs at a time
        tbb::make_filter<void, std::size_t>(tbb::filter_mode::serial_in_order,
                                            [&](tbb::flow_control& fc) -> std::size_t {
                                              happensAfter(&before), happensAfter(&next);
                                              if (next == n || stopRequested(options)) fc.stop();
                                              const std::size_t i = next++;  // ignored after stop()
                                              return happensBefore(&next), i;
                                            }) &
            tbb::make_filter<std::size_t, void>(tbb::filter_mode::parallel, [&](std::size_t i) {
              happensAfter(&before);
              // Isolated: a thread that waits in this run's flow graph takes only this run's
              // tasks, never a whole other run, which would hold this one up until that one ended.
              tbb::this_task_arena::isolate([&] { run(i); });
              happensBefore(&after);
            }));
  });
  happensAfter(&after), happensAfter(&next);  // the serial filter's last call (the one that stops) runs no run
}

void notify(const BatchOptions& options, const std::string& what) {
  if (options.notice) options.notice(what);
}

/// results.csv ready to append to: with --resume its rows read back (a last row cut short
/// dropped: the file rewritten without it), else a fresh file with the header only.
/// The output folder, ready for the batch's files; bad input (exit 2) when it, or its
/// results.csv, is something else already there.
/// OUTPUT/batch.yaml: the batch file as it was run, for `rhecs batch report` (the folder then
/// says what it holds without the file that made it).
void keepBatchFile(const BatchSpec& spec) {
  const TextFile file = readTextFile(spec.file);
  if (!file.ok()) return;  // a batch given as text (the tests): nothing to keep
  const fs::path copy = fs::path(spec.output) / kBatchFileCopy;
  if (std::error_code ec; fs::equivalent(copy, spec.file, ec)) return;  // its output is its own folder, and it is named so
  writeFileAtomically(copy.string(), file.text);
}

void prepareOutput(const BatchSpec& spec, const std::string& results_path) {
  std::error_code ec;
  if (fs::exists(spec.output, ec) && !fs::is_directory(spec.output, ec))
    throw BatchInputError(spec.output + ": not a folder: the batch writes results.csv, summary.csv and logs/ there");
  fs::create_directories(spec.output);
  if (fs::exists(results_path, ec) && !fs::is_regular_file(results_path, ec))
    throw BatchInputError(results_path + ": not a regular file (a folder?): the batch writes its results here; move it away");
  keepBatchFile(spec);
}

std::map<std::string, BatchResult> startResults(const BatchSpec& spec, const BatchOptions& options, const std::string& path) {
  std::error_code ec;
  if (!options.resume || !fs::exists(path, ec) || (fs::is_regular_file(path, ec) && fs::file_size(path, ec) == 0)) {
    writeFileAtomically(path, resultsHeader(spec) + "\n");
    return {};
  }
  ResultsFile file = readResults(spec, path);
  if (file.cut_line || !file.ends_whole) {
    std::string text = file.header + "\n";
    for (const std::string& row : file.rows) text += row + "\n";
    writeFileAtomically(path, text);
    if (file.cut_line)
      notify(options, path + ":" + std::to_string(file.cut_line) + ": its last row was cut short (a stop while it was written): " +
                        "dropped, its run runs again");
  }
  return std::move(file.results);
}

}  // namespace

int batchJobs(int jobs, std::size_t runs) {
  const std::size_t threads = std::max<std::size_t>(2, 4 * std::size_t{std::thread::hardware_concurrency()});
  return static_cast<int>(std::max<std::size_t>(1, std::min({static_cast<std::size_t>(std::max(jobs, 1)), runs, threads})));
}

std::string batchResultRow(const BatchResult& r) { return resultsRow(r, 17); }

BatchResult parseBatchResultRow(const BatchSpec& spec, const std::string& row) {
  const std::vector<std::string> columns = csvSplit(resultsHeader(spec)), f = csvSplit(row);
  const std::string what = "a result row of " + spec.file;
  if (f.size() != columns.size())
    throw inputError(what, 0, "a row of " + std::to_string(f.size()) + " fields, the header has " + std::to_string(columns.size()));
  return parseRow(f, columns, what, 0, spec.axes.size(), spec.metrics.size(), true);
}

std::vector<BatchResult> runBatch(const BatchSpec& spec, const Registry& registry, const BatchOptions& options, const BatchExecutor& executor) {
  const std::string results_path = (fs::path(spec.output) / "results.csv").string();
  prepareOutput(spec, results_path);
  const std::map<std::string, BatchResult> done = startResults(spec, options, results_path);
  const std::vector<BatchRun> todo = runsToDo(spec, options, done);
  RowAppender csv(results_path);

  std::vector<BatchResult> results;
  for (const auto& [k, r] : done) results.push_back(r);
  std::mutex mutex;
  std::size_t finished = 0;
  const BatchRecord record = [&](BatchResult r) {
    if (r.status == "interrupted") return;  // not recorded: --resume runs it again
    std::lock_guard lock(mutex);
    csv.append(resultsRow(r));  // whole and on disk: a stop or a crash loses at most the runs in progress
    results.push_back(std::move(r));
    if (options.progress) options.progress(results.back(), ++finished, todo.size());
  };
  if (executor) {
    executor(todo, record);
  } else {
    const int jobs = batchJobs(options.jobs, todo.size());
    if (jobs < options.jobs)
      notify(options, "--jobs " + std::to_string(options.jobs) + " capped to " + std::to_string(jobs) + " (at most the " +
                          std::to_string(todo.size()) + " runs to do and 4 × the hardware threads, at least 2)");
    inParallel(todo.size(), jobs, options, [&](std::size_t i) {
      if (!stopRequested(options)) record(runBatchOne(spec, todo[i], registry, options));
    });
  }
  std::sort(results.begin(), results.end(), [](const BatchResult& a, const BatchResult& b) { return a.run.index < b.run.index; });
  writeBatchSummary(spec, results);
  return results;
}

void writeBatchSummary(const BatchSpec& spec, const std::vector<BatchResult>& results) {
  std::ostringstream summary;
  summary << "variant";
  for (const BatchAxis& a : spec.axes) summary << "," << csvField(a.name);
  summary << ",runs,ok";
  for (const std::string& m : spec.metrics)
    for (const char* s : {"median", "p90", "mean", "std"}) summary << "," << csvField(m + "." + s);
  summary << "\n";
  const std::vector<VariantStats> variants = summarize(spec, results);
  for (std::size_t v = 0; v < variants.size(); ++v) {
    summary << v;
    for (const std::string& l : variants[v].labels) summary << "," << csvField(l);
    summary << "," << variants[v].runs << "," << variants[v].ok;
    for (const auto& values : variants[v].values)
      summary << "," << number(percentile(values, 0.5)) << "," << number(percentile(values, 0.9)) << "," << number(mean(values)) << ","
              << number(stddev(values));
    summary << "\n";
  }
  writeFileAtomically((fs::path(spec.output) / "summary.csv").string(), summary.str());
}

namespace {

std::vector<BatchResult> byIndex(const std::map<std::string, BatchResult>& results) {
  std::vector<BatchResult> out;
  for (const auto& [key, r] : results) out.push_back(r);
  std::sort(out.begin(), out.end(), [](const BatchResult& a, const BatchResult& b) { return a.run.index < b.run.index; });
  return out;
}

}  // namespace

std::vector<BatchResult> readBatchResults(const BatchSpec& spec, const std::string& results_csv) {
  const ResultsFile file = readResults(spec, results_csv);
  if (file.cut_line) throw inputError(results_csv, file.cut_line, "the last row is cut short (no newline at its end, or too few fields)");
  return byIndex(file.results);
}

std::vector<BatchResult> mergeBatchResults(const BatchSpec& spec, const std::vector<std::string>& results_csvs) {
  std::map<std::string, BatchResult> all;
  for (const std::string& path : results_csvs)
    for (auto& r : readBatchResults(spec, path)) all[r.run.key()] = r;
  const std::vector<BatchResult> out = byIndex(all);
  fs::create_directories(spec.output);
  keepBatchFile(spec);
  const fs::path target = fs::path(spec.output) / "results.csv";
  if (std::error_code ec; fs::exists(target, ec)) {
    const std::size_t had = readResults(spec, target.string()).results.size();
    if (had > out.size())
      throw BatchInputError("refused: " + target.string() + " holds " + std::to_string(had) + " runs, the merge only " +
                            std::to_string(out.size()) + "; it is left as it is (move it away to replace it)");
  }
  std::string text = resultsHeader(spec) + "\n";
  for (const BatchResult& r : out) text += resultsRow(r) + "\n";
  writeFileAtomically(target.string(), text);
  writeBatchSummary(spec, out);
  return out;
}

std::string batchSummaryTable(const BatchSpec& spec, const std::vector<BatchResult>& results) {
  const std::vector<VariantStats> variants = summarize(spec, results);
  std::vector<std::vector<std::string>> rows;
  std::vector<std::string> head;
  for (const BatchAxis& a : spec.axes) head.push_back(a.name);
  head.push_back("ok");
  for (const std::string& m : spec.metrics) head.push_back(m + ": median, p90 (mean ± std)");
  rows.push_back(head);
  for (const VariantStats& v : variants) {
    std::vector<std::string> row = v.labels;
    row.push_back(std::to_string(v.ok) + "/" + std::to_string(v.runs));
    for (const auto& values : v.values) {
      char b[96];
      if (values.empty()) std::snprintf(b, sizeof b, "-");
      else if (values.size() == 1) std::snprintf(b, sizeof b, "%.4g", values[0]);
      else
        std::snprintf(b, sizeof b, "%.4g, %.4g (%.4g ± %.2g)", percentile(values, 0.5), percentile(values, 0.9), mean(values),
                      stddev(values));
      row.push_back(b);
    }
    rows.push_back(row);
  }
  std::vector<std::size_t> width(head.size(), 0);
  for (const auto& r : rows)
    for (std::size_t c = 0; c < r.size(); ++c) width[c] = std::max(width[c], r[c].size());
  std::string out;
  for (const auto& r : rows) {
    for (std::size_t c = 0; c < r.size(); ++c) out += r[c] + std::string(width[c] - r[c].size() + 2, ' ');
    out += "\n";
  }
  return out;
}

}  // namespace rhecs
