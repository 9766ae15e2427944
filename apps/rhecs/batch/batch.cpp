#include "batch/batch.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "rhecs/engine/engine.hpp"
#include "rhecs/engine/stats.hpp"

namespace rhecs {

namespace {

namespace fs = std::filesystem;

SourceLoc locOf(const YAML::Node& n, const std::string& file) {
  const YAML::Mark m = n.Mark();
  return m.line < 0 ? SourceLoc{file, 0, 0} : SourceLoc{file, m.line + 1, m.column + 1};
}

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

std::string number(double v) {
  if (std::isnan(v)) return "";
  std::ostringstream o;
  o.precision(8);
  o << v;
  return o.str();
}

}  // namespace

BatchLoad loadBatchFile(const std::string& path) {
  BatchLoad out;
  auto error = [&](const SourceLoc& l, std::string m) { out.errors.push_back({l, std::move(m)}); };
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    error({path, 0, 0}, "cannot read the batch file");
    return out;
  } catch (const YAML::Exception& e) {
    error({path, e.mark.line + 1, e.mark.column + 1}, "not valid YAML: " + e.msg);
    return out;
  }
  if (!root.IsMap()) {
    error(locOf(root, path), "a batch file is a map with base, vary, repeat, metrics, output");
    return out;
  }
  BatchSpec spec;
  spec.file = path;
  const fs::path dir = fs::path(path).parent_path();
  const std::set<std::string> known = {"base", "vary", "repeat", "metrics", "output"};
  for (const auto& kv : root)
    if (!known.count(kv.first.as<std::string>()))
      error(locOf(kv.first, path), "unknown key '" + kv.first.as<std::string>() + "' (valid: base, vary, repeat, metrics, output)");
  auto scalar = [&](const char* key, bool required) -> std::string {
    const YAML::Node n = root[key];
    if (!n) {
      if (required) error({path, 1, 1}, std::string("missing '") + key + "'");
      return "";
    }
    if (!n.IsScalar()) return error(locOf(n, path), std::string("'") + key + "' must be a path"), "";
    return n.Scalar();
  };
  if (const std::string base = scalar("base", true); !base.empty()) spec.base = (dir / base).lexically_normal().string();
  if (const std::string o = scalar("output", true); !o.empty()) spec.output = (dir / o).lexically_normal().string();
  if (const YAML::Node vary = root["vary"]; vary) {
    if (!vary.IsSequence()) error(locOf(vary, path), "'vary' must be a list of axes");
    else
      for (const YAML::Node& a : vary) {
        BatchAxis axis;
        axis.loc = locOf(a, path);
        if (!a.IsMap() || !a["name"] || !a["name"].IsScalar()) {
          error(axis.loc, "an axis needs 'name' and either 'alternatives' or 'path' with 'values' or 'range'");
          continue;
        }
        axis.name = a["name"].Scalar();
        for (const auto& kv : a)
          if (!std::set<std::string>{"name", "alternatives", "path", "values", "range"}.count(kv.first.as<std::string>()))
            error(locOf(kv.first, path), "unknown key '" + kv.first.as<std::string>() + "' in axis '" + axis.name +
                                             "' (valid: name, alternatives, path, values, range)");
        if (const YAML::Node alts = a["alternatives"]; alts) {
          if (!alts.IsMap() || alts.size() == 0) {
            error(locOf(alts, path), "'alternatives' must map each label to its overrides { path: value, ... }");
            continue;
          }
          for (const auto& kv : alts) {
            if (!kv.second.IsMap()) {
              error(locOf(kv.second, path), "alternative '" + kv.first.as<std::string>() + "' must be a map { path: value, ... }");
              continue;
            }
            axis.labels.push_back(kv.first.as<std::string>());
            axis.overrides.emplace_back();
            for (const auto& o : kv.second) axis.overrides.back().push_back(o.first.as<std::string>() + "=" + yamlText(o.second));
          }
        } else if (const YAML::Node p = a["path"]; p && p.IsScalar()) {
          const YAML::Node values = a["values"], range = a["range"];
          if (values && values.IsSequence() && values.size() > 0) {
            for (const YAML::Node& v : values) axis.labels.push_back(yamlText(v));
          } else if (range && range.IsSequence() && range.size() == 3) {
            double from = 0, to = 0, step = 0;
            try {
              from = range[0].as<double>(), to = range[1].as<double>(), step = range[2].as<double>();
            } catch (const YAML::Exception&) {
              error(locOf(range, path), "'range' is [from, to, step], three numbers");
              continue;
            }
            if (!(step > 0) || to < from || (to - from) / step > 10000) {
              error(locOf(range, path), "'range' needs step > 0, to ≥ from and at most 10000 values");
              continue;
            }
            for (int i = 0; from + i * step <= to + 1e-9 * step; ++i) axis.labels.push_back(number(from + i * step));
          } else {
            error(axis.loc, "axis '" + axis.name + "' needs 'values' (a non-empty list) or 'range' [from, to, step]");
            continue;
          }
          for (const std::string& v : axis.labels) axis.overrides.push_back({p.Scalar() + "=" + v});
        } else {
          error(axis.loc, "axis '" + axis.name + "' needs 'alternatives', or 'path' with 'values' or 'range'");
          continue;
        }
        for (const BatchAxis& other : spec.axes)
          if (other.name == axis.name) error(axis.loc, "two axes are named '" + axis.name + "'");
        spec.axes.push_back(std::move(axis));
      }
  }
  if (const YAML::Node r = root["repeat"]; r) {
    spec.repeat_loc = locOf(r, path);
    if (!r.IsMap() || !r["path"] || !r["path"].IsScalar() || !(r["seeds"] || r["count"])) {
      error(spec.repeat_loc, "'repeat' is { path: resources.NAME.params.seed, seeds: [..] } or { path: ..., count: N }");
    } else {
      spec.seed_path = r["path"].Scalar();
      try {
        if (r["seeds"]) spec.seeds = r["seeds"].as<std::vector<std::int64_t>>();
        else
          for (std::int64_t s = 1; s <= r["count"].as<std::int64_t>(); ++s) spec.seeds.push_back(s);
      } catch (const YAML::Exception&) {
        error(spec.repeat_loc, "'seeds' must be a list of whole numbers, 'count' a whole number");
      }
      if (spec.seeds.empty()) error(spec.repeat_loc, "'repeat' gives no seeds");
    }
  }
  if (const YAML::Node m = root["metrics"]; !m || !m.IsSequence() || m.size() == 0) {
    error(m ? locOf(m, path) : SourceLoc{path, 1, 1}, "'metrics' must list the summary values to collect, e.g. [errors.reach_error_mm]");
  } else {
    for (const YAML::Node& x : m) {
      if (!x.IsScalar() || x.Scalar().find('.') == std::string::npos) {
        error(locOf(x, path), "a metric is STAGE.KEY, stats.KEY or stats.STAGE.KEY");
        continue;
      }
      spec.metrics.push_back(x.Scalar()), spec.metric_locs.push_back(locOf(x, path));
    }
  }
  if (out.errors.empty()) out.spec = std::move(spec);
  return out;
}

std::string BatchRun::key() const {
  std::string k;
  for (const std::string& l : labels) k += l + "|";
  return k + (seed ? std::to_string(*seed) : "");
}

std::vector<BatchRun> expandBatch(const BatchSpec& spec) {
  std::vector<BatchRun> runs(1);
  for (const BatchAxis& axis : spec.axes) {
    std::vector<BatchRun> next;
    for (const BatchRun& r : runs)
      for (std::size_t c = 0; c < axis.labels.size(); ++c) {
        BatchRun n = r;
        n.labels.push_back(axis.labels[c]);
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
  const PipelineLoad base = loadPipelineFile(spec.base, registry);
  if (!base.ok()) {
    for (const Diagnostic& d : base.errors) out.push_back(d);
    return out;
  }
  // Each axis choice on its own (with the seed override), so a problem names its axis and label.
  std::set<std::string> seen;
  for (const BatchAxis& axis : spec.axes)
    for (std::size_t c = 0; c < axis.labels.size(); ++c) {
      std::vector<std::string> o = axis.overrides[c];
      if (!spec.seeds.empty()) o.push_back(spec.seed_path + "=" + std::to_string(spec.seeds.front()));
      const PipelineLoad l = loadPipelineFile(spec.base, registry, o);
      for (const Diagnostic& d : l.errors)
        if (seen.insert(d.str()).second)
          out.push_back({axis.loc, "axis '" + axis.name + "', choice '" + axis.labels[c] + "': " + d.str()});
    }
  if (spec.axes.empty() && !spec.seeds.empty()) {
    const PipelineLoad l = loadPipelineFile(spec.base, registry, {spec.seed_path + "=" + std::to_string(spec.seeds.front())});
    for (const Diagnostic& d : l.errors) out.push_back({spec.repeat_loc, "repeat: " + d.str()});
  }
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

BatchResult runBatchOne(const BatchSpec& spec, const BatchRun& run, const Registry& registry) {
  BatchResult out;
  out.run = run;
  out.metrics.assign(spec.metrics.size(), NAN);
  const auto t0 = std::chrono::steady_clock::now();
  const PipelineLoad l = loadPipelineFile(spec.base, registry, run.overrides);
  if (!l.ok()) {
    out.status = "invalid", out.error = l.errors.empty() ? "does not load" : l.errors.front().str();
    return out;
  }
  Engine engine(*l.pipeline);
  const RunResult r = engine.run();
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  out.status = r.status == RunStatus::Completed ? "ok" : "failed";
  out.error = r.error;
  for (std::size_t i = 0; i < spec.metrics.size(); ++i) out.metrics[i] = metricOf(r, spec.metrics[i]);
  return out;
}

namespace {

std::string resultsHeader(const BatchSpec& spec) {
  std::string h = "run";
  for (const BatchAxis& a : spec.axes) h += "," + csvField(a.name);
  h += ",seed";
  for (const std::string& m : spec.metrics) h += "," + csvField(m);
  return h + ",status,error,wall_s";
}

std::string resultsRow(const BatchResult& r) {
  std::string row = std::to_string(r.run.index);
  for (const std::string& l : r.run.labels) row += "," + csvField(l);
  row += "," + (r.run.seed ? std::to_string(*r.run.seed) : std::string());
  for (double m : r.metrics) row += "," + number(m);
  return row + "," + r.status + "," + csvField(r.error) + "," + number(r.wall_s);
}

/// The results already in results.csv (for --resume), by run key; the header must match.
std::map<std::string, BatchResult> readResults(const BatchSpec& spec, const std::string& path) {
  std::map<std::string, BatchResult> out;
  std::ifstream in(path);
  std::string line;
  if (!std::getline(in, line)) return out;
  if (line != resultsHeader(spec))
    throw std::runtime_error(path + " was written by a different batch (its header differs): move it away or run without --resume");
  const std::size_t axes = spec.axes.size(), metrics = spec.metrics.size();
  while (std::getline(in, line)) {
    const auto f = csvSplit(line);
    if (f.size() != 1 + axes + 1 + metrics + 3) continue;  // a row cut short by a crash: run it again
    BatchResult r;
    r.run.index = std::stoul(f[0]);
    r.run.labels.assign(f.begin() + 1, f.begin() + 1 + static_cast<long>(axes));
    if (!f[1 + axes].empty()) r.run.seed = std::stoll(f[1 + axes]);
    for (std::size_t m = 0; m < metrics; ++m) {
      const std::string& v = f[2 + axes + m];
      r.metrics.push_back(v.empty() ? NAN : std::stod(v));
    }
    r.status = f[2 + axes + metrics], r.error = f[3 + axes + metrics];
    r.wall_s = f[4 + axes + metrics].empty() ? 0 : std::stod(f[4 + axes + metrics]);
    out[r.run.key()] = r;
  }
  return out;
}

struct VariantStats {
  std::vector<std::string> labels;
  int runs = 0, ok = 0;
  std::vector<std::vector<double>> values;  // per metric, over the ok runs
};

std::vector<VariantStats> summarize(const BatchSpec& spec, const std::vector<BatchResult>& results) {
  std::vector<VariantStats> out;
  std::map<std::vector<std::string>, std::size_t> at;
  for (const BatchResult& r : results) {
    auto [it, added] = at.try_emplace(r.run.labels, out.size());
    if (added) out.push_back({r.run.labels, 0, 0, std::vector<std::vector<double>>(spec.metrics.size())});
    VariantStats& v = out[it->second];
    ++v.runs;
    if (r.status != "ok") continue;
    ++v.ok;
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

std::vector<BatchResult> runBatch(const BatchSpec& spec, const Registry& registry, const BatchOptions& options) {
  fs::create_directories(spec.output);
  const std::string results_path = (fs::path(spec.output) / "results.csv").string();
  const std::vector<BatchRun> all = expandBatch(spec);
  std::map<std::string, BatchResult> done;
  if (options.resume) done = readResults(spec, results_path);
  std::vector<BatchRun> todo;
  for (const BatchRun& r : all)
    if (static_cast<int>(r.index % static_cast<std::size_t>(options.shard_count)) == options.shard_index && !done.count(r.key()))
      todo.push_back(r);
  const bool append = options.resume && !done.empty();
  std::ofstream csv(results_path, append ? std::ios::app : std::ios::trunc);
  if (!csv) throw std::runtime_error("cannot write " + results_path);
  if (!append) csv << resultsHeader(spec) << "\n" << std::flush;

  std::vector<BatchResult> results;
  for (const auto& [k, r] : done) results.push_back(r);
  std::mutex mutex;
  std::atomic<std::size_t> next{0};
  std::size_t finished = 0;
  auto worker = [&] {
    for (std::size_t i; (i = next.fetch_add(1)) < todo.size();) {
      BatchResult r;
      try {
        r = runBatchOne(spec, todo[i], registry);
      } catch (const std::exception& e) {
        r.run = todo[i], r.status = "failed", r.error = e.what(), r.metrics.assign(spec.metrics.size(), NAN);
      }
      std::lock_guard lock(mutex);
      csv << resultsRow(r) << "\n" << std::flush;  // a crash loses at most the runs in progress
      results.push_back(r);
      ++finished;
      if (options.progress) options.progress(r, finished, todo.size());
    }
  };
  std::vector<std::thread> threads;
  for (int j = 0; j < std::max(1, options.jobs); ++j) threads.emplace_back(worker);
  for (std::thread& t : threads) t.join();
  std::sort(results.begin(), results.end(), [](const BatchResult& a, const BatchResult& b) { return a.run.index < b.run.index; });

  writeBatchSummary(spec, results);
  return results;
}

void writeBatchSummary(const BatchSpec& spec, const std::vector<BatchResult>& results) {
  std::ofstream summary((fs::path(spec.output) / "summary.csv").string());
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
}

std::vector<BatchResult> readBatchResults(const BatchSpec& spec, const std::string& results_csv) {
  std::vector<BatchResult> out;
  for (auto& [key, r] : readResults(spec, results_csv)) out.push_back(r);
  std::sort(out.begin(), out.end(), [](const BatchResult& a, const BatchResult& b) { return a.run.index < b.run.index; });
  return out;
}

std::vector<BatchResult> mergeBatchResults(const BatchSpec& spec, const std::vector<std::string>& results_csvs) {
  std::map<std::string, BatchResult> all;
  for (const std::string& path : results_csvs) {
    if (!fs::exists(path)) throw std::runtime_error("no such file: " + path);
    for (auto& [key, r] : readResults(spec, path)) all[key] = r;
  }
  std::vector<BatchResult> out;
  for (auto& [key, r] : all) out.push_back(r);
  std::sort(out.begin(), out.end(), [](const BatchResult& a, const BatchResult& b) { return a.run.index < b.run.index; });
  fs::create_directories(spec.output);
  std::ofstream csv((fs::path(spec.output) / "results.csv").string());
  csv << resultsHeader(spec) << "\n";
  for (const BatchResult& r : out) csv << resultsRow(r) << "\n";
  if (!csv) throw std::runtime_error("cannot write " + (fs::path(spec.output) / "results.csv").string());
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
