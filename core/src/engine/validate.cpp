// Checking a parsed pipeline against the registry's contracts, and building the Pipeline plan.
// Every problem found is reported (not just the first), each at its place in the file.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <set>
#include <sstream>

#include "pipeline_spec.hpp"
#include "rhecs/engine/pipeline.hpp"
#include "text.hpp"

namespace rhecs {

std::string SourceLoc::str() const {
  if (line <= 0) return file;
  return file + ":" + std::to_string(line) + ":" + std::to_string(col);
}

namespace {

using spec::Entry;
using spec::Value;

struct Checker {
  const Registry& registry;
  std::vector<Diagnostic>& errors;
  // resource name → its declared type (when known), for Resource params
  std::map<std::string, std::string, std::less<>> resource_types;
  // resource name → what it serves: its type and the interfaces it provides
  std::map<std::string, const ResourceContract*, std::less<>> resource_contracts;

  void error(const SourceLoc& l, std::string msg) { errors.push_back({l, std::move(msg)}); }

  static bool parseInt(const std::string& s, std::int64_t& out) {
    auto res = std::from_chars(s.data(), s.data() + s.size(), out);
    return res.ec == std::errc() && res.ptr == s.data() + s.size();
  }
  static bool parseDouble(const std::string& s, double& out) {
    auto res = std::from_chars(s.data(), s.data() + s.size(), out);
    return res.ec == std::errc() && res.ptr == s.data() + s.size() && std::isfinite(out);
  }
  static std::string describe(const YAML::Node& n) {
    if (n.IsScalar()) return "'" + n.Scalar() + "'";
    if (n.IsNull()) return "nothing";
    if (n.IsSequence()) return "a list";
    if (n.IsMap()) return "a map";
    return "an undefined value";
  }

  std::string rangeText(const ParamSpec& p) const {
    std::string lo = p.min ? text::formatNumber(*p.min) : "-inf", hi = p.max ? text::formatNumber(*p.max) : "inf";
    return "[" + lo + ", " + hi + "]" + (p.unit.empty() ? "" : " " + p.unit);
  }
  bool inRange(const ParamSpec& p, double v) const { return !((p.min && v < *p.min) || (p.max && v > *p.max)); }

  /// Converts a value for its declared parameter; reports and returns nullopt when invalid.
  std::optional<ParamValue> convert(const ParamSpec& p, const Value& v, const std::string& owner) {
    const std::string what = "parameter '" + p.name + "' of " + owner;
    const YAML::Node& n = v.node;
    switch (p.type) {
      case ParamType::Bool: {
        bool b;
        if (n.IsScalar() && YAML::convert<bool>::decode(n, b)) return b;
        error(v.loc, what + " expects true or false, got " + describe(n));
        return std::nullopt;
      }
      case ParamType::Int: {
        std::int64_t i;
        if (!n.IsScalar() || !parseInt(n.Scalar(), i)) {
          error(v.loc, what + " expects an integer, got " + describe(n));
          return std::nullopt;
        }
        if (!inRange(p, static_cast<double>(i))) {
          error(v.loc, what + ": " + std::to_string(i) + " is out of range " + rangeText(p));
          return std::nullopt;
        }
        return i;
      }
      case ParamType::Double: {
        double d;
        if (!n.IsScalar() || !parseDouble(n.Scalar(), d)) {
          error(v.loc, what + " expects a number, got " + describe(n));
          return std::nullopt;
        }
        if (!inRange(p, d)) {
          error(v.loc, what + ": " + text::formatNumber(d) + " is out of range " + rangeText(p));
          return std::nullopt;
        }
        return d;
      }
      case ParamType::String: {
        if (!n.IsScalar()) {
          error(v.loc, what + " expects a string, got " + describe(n));
          return std::nullopt;
        }
        const std::string& s = n.Scalar();
        if (!p.choices.empty() && std::find(p.choices.begin(), p.choices.end(), s) == p.choices.end()) {
          error(v.loc, what + ": '" + s + "' is not one of " + text::quoteList(p.choices) + text::didYouMean(s, p.choices));
          return std::nullopt;
        }
        return s;
      }
      case ParamType::DoubleList: {
        if (!n.IsSequence()) {
          error(v.loc, what + " expects a list of numbers like [1, 2, 3], got " + describe(n));
          return std::nullopt;
        }
        std::vector<double> out;
        bool ok = true;
        for (const auto& item : n) {
          double d;
          SourceLoc il = spec::locOf(item, v.loc.file);
          if (v.loc.line == 0) il = v.loc;
          if (!item.IsScalar() || !parseDouble(item.Scalar(), d)) {
            error(il, what + ": list item " + describe(item) + " is not a number");
            ok = false;
          } else if (!inRange(p, d)) {
            error(il, what + ": list item " + text::formatNumber(d) + " is out of range " + rangeText(p));
            ok = false;
          } else {
            out.push_back(d);
          }
        }
        if (ok && p.list_size && out.size() != *p.list_size) {
          error(v.loc, what + " expects exactly " + std::to_string(*p.list_size) + " numbers, got " + std::to_string(out.size()));
          ok = false;
        }
        if (!ok) return std::nullopt;
        return out;
      }
      case ParamType::Resource: {
        if (!n.IsScalar()) {
          error(v.loc, what + " expects the name of a resource, got " + describe(n));
          return std::nullopt;
        }
        const std::string& name = n.Scalar();
        auto it = resource_types.find(name);
        if (it == resource_types.end()) {
          std::vector<std::string> names;
          for (auto& [k, t] : resource_types) names.push_back(k);
          error(v.loc, what + ": no resource named '" + name + "' under resources:; declared: " + text::join(names) +
                           text::didYouMean(name, names) + " (it must be a '" + p.resource_type + "')");
          return std::nullopt;
        }
        auto contract = resource_contracts.find(name);
        if (!it->second.empty() && contract != resource_contracts.end() && !contract->second->serves(p.resource_type)) {
          error(v.loc, what + ": resource '" + name + "' is a '" + it->second + "', this parameter needs a '" +
                           p.resource_type + "' (a resource of that type, or one that provides it)");
          return std::nullopt;
        }
        return name;
      }
    }
    return std::nullopt;
  }

  /// All declared params, given or defaulted; reports unknown and missing ones.
  std::map<std::string, ParamValue, std::less<>> params(const std::vector<ParamSpec>& specs,
                                                        const std::vector<Entry>& given, const std::string& owner,
                                                        const SourceLoc& owner_loc) {
    std::map<std::string, ParamValue, std::less<>> out;
    std::vector<std::string> names;
    for (auto& p : specs) names.push_back(p.name);
    for (const Entry& e : given) {
      auto it = std::find_if(specs.begin(), specs.end(), [&](auto& p) { return p.name == e.key; });
      if (it == specs.end()) {
        error(e.key_loc, "unknown parameter '" + e.key + "' for " + owner + text::didYouMean(e.key, names) +
                             "; parameters: " + text::join(names));
        continue;
      }
      if (auto value = convert(*it, e.value, owner)) out[e.key] = std::move(*value);
    }
    for (const ParamSpec& p : specs) {
      bool given_here = std::any_of(given.begin(), given.end(), [&](auto& e) { return e.key == p.name; });
      if (given_here) continue;
      if (p.default_value) out[p.name] = *p.default_value;
      else error(owner_loc, owner + " needs parameter '" + p.name + "' (" + toString(p.type) + ": " + p.doc + ")");
    }
    return out;
  }
};

std::string stageOwner(const spec::Node& n) { return "stage '" + n.name + "' (" + n.type + ")"; }

RunOptions checkRun(const std::vector<Entry>& run, Checker& c) {
  RunOptions r;
  const std::vector<std::string> keys = {"frames", "max_in_flight", "clock", "rate_hz"};
  for (const Entry& e : run) {
    const YAML::Node& n = e.value.node;
    std::int64_t i;
    double d;
    if (e.key == "frames") {
      if (n.IsScalar() && Checker::parseInt(n.Scalar(), i) && i >= 0) r.frames = static_cast<std::uint64_t>(i);
      else c.error(e.value.loc, "run.frames expects a whole number >= 0 (0: until a stage ends the run), got " + Checker::describe(n));
    } else if (e.key == "max_in_flight") {
      if (n.IsScalar() && Checker::parseInt(n.Scalar(), i) && i >= 1 && i <= 64) r.max_in_flight = static_cast<int>(i);
      else c.error(e.value.loc, "run.max_in_flight expects a whole number in [1, 64], got " + Checker::describe(n));
    } else if (e.key == "clock") {
      if (n.IsScalar() && n.Scalar() == "simulated") r.clock = ClockKind::Simulated;
      else if (n.IsScalar() && n.Scalar() == "realtime") r.clock = ClockKind::Realtime;
      else {
        std::string got = n.IsScalar() ? n.Scalar() : "";
        c.error(e.value.loc, "run.clock expects 'simulated' or 'realtime', got " + Checker::describe(n) +
                                 text::didYouMean(got, {"simulated", "realtime"}));
      }
    } else if (e.key == "rate_hz") {
      if (n.IsScalar() && Checker::parseDouble(n.Scalar(), d) && d > 0 && d <= 100000) r.rate_hz = d;
      else c.error(e.value.loc, "run.rate_hz expects a number in (0, 100000] Hz, got " + Checker::describe(n));
    } else {
      c.error(e.key_loc, "unknown run option '" + e.key + "'; valid: " + text::join(keys) + text::didYouMean(e.key, keys));
    }
  }
  return r;
}

/// Orders nodes so that each comes after those it depends on (Kahn, keeping file order among
/// ready nodes). Returns false and the cycle's path when there is one.
bool topoOrder(const std::vector<std::vector<std::size_t>>& deps, std::vector<std::size_t>& order,
               std::vector<std::size_t>& cycle) {
  const std::size_t n = deps.size();
  std::vector<int> state(n, 0);  // 0 new, 1 on stack, 2 done
  std::vector<std::size_t> stack;
  std::function<bool(std::size_t)> visit = [&](std::size_t v) {
    state[v] = 1;
    stack.push_back(v);
    for (std::size_t d : deps[v]) {
      if (state[d] == 1) {
        auto at = std::find(stack.begin(), stack.end(), d);
        cycle.assign(at, stack.end());
        cycle.push_back(d);
        return false;
      }
      if (state[d] == 0 && !visit(d)) return false;
    }
    stack.pop_back();
    state[v] = 2;
    order.push_back(v);
    return true;
  };
  for (std::size_t v = 0; v < n; ++v)
    if (state[v] == 0 && !visit(v)) return false;
  return true;
}

PipelineLoad check(spec::Spec& s, const Registry& registry, std::vector<Diagnostic> errors) {
  Checker c{registry, errors, {}, {}};
  Pipeline pl;
  pl.file = s.file;
  pl.name = s.name;
  if (pl.name.empty()) {
    std::string stem = s.file;
    if (auto slash = stem.rfind('/'); slash != std::string::npos) stem = stem.substr(slash + 1);
    if (auto dot = stem.rfind('.'); dot != std::string::npos) stem = stem.substr(0, dot);
    pl.name = stem;
  }

  // ---- resources -------------------------------------------------------------------------
  const std::vector<std::string> resource_type_names = registry.resourceTypes();
  const std::vector<std::string> stage_type_names = registry.stageTypes();
  std::vector<const ResourceType*> rtypes(s.resources.size(), nullptr);
  for (std::size_t i = 0; i < s.resources.size(); ++i) {
    const spec::Node& r = s.resources[i];
    if (!r.has_type) {
      c.resource_types[r.name] = "";
      continue;
    }
    rtypes[i] = registry.findResource(r.type);
    c.resource_types[r.name] = rtypes[i] ? r.type : "";
    if (rtypes[i]) c.resource_contracts[r.name] = &rtypes[i]->contract;
    if (!rtypes[i]) {
      std::string hint = registry.findStage(r.type) ? " ('" + r.type + "' is a stage type: it belongs under stages:)"
                                                    : text::didYouMean(r.type, resource_type_names);
      c.error(r.type_loc, "unknown resource type '" + r.type + "'" + hint + "; resource types: " +
                              text::join(resource_type_names) + " (see 'rhecs stages -v' for plugins that failed to load)");
    }
  }
  std::vector<std::vector<std::size_t>> rdeps(s.resources.size());
  std::vector<PipelineResource> resources(s.resources.size());
  for (std::size_t i = 0; i < s.resources.size(); ++i) {
    const spec::Node& r = s.resources[i];
    resources[i].name = r.name;
    resources[i].loc = r.loc;
    resources[i].type = rtypes[i];
    if (!rtypes[i]) continue;
    const std::string owner = "resource '" + r.name + "' (" + r.type + ")";
    resources[i].params = c.params(rtypes[i]->contract.params(), r.params, owner, r.loc);
    for (const ParamSpec& p : rtypes[i]->contract.params()) {
      if (p.type != ParamType::Resource) continue;
      auto it = resources[i].params.find(p.name);
      if (it == resources[i].params.end()) continue;
      const std::string& target = std::get<std::string>(it->second);
      for (std::size_t j = 0; j < s.resources.size(); ++j)
        if (s.resources[j].name == target) rdeps[i].push_back(j);
    }
  }
  std::vector<std::size_t> rorder, rcycle;
  if (!topoOrder(rdeps, rorder, rcycle)) {
    std::vector<std::string> path;
    for (auto v : rcycle) path.push_back(s.resources[v].name);
    c.error(s.resources[rcycle.front()].loc, "resources refer to each other in a cycle: " + text::join(path, " -> "));
  }

  // ---- stages ----------------------------------------------------------------------------
  std::map<std::string, std::size_t, std::less<>> stage_index;
  std::vector<std::string> stage_names;
  for (std::size_t i = 0; i < s.stages.size(); ++i) {
    stage_index[s.stages[i].name] = i;
    stage_names.push_back(s.stages[i].name);
  }
  std::vector<const StageType*> stypes(s.stages.size(), nullptr);
  for (std::size_t i = 0; i < s.stages.size(); ++i) {
    const spec::Node& st = s.stages[i];
    if (!st.has_type) continue;
    stypes[i] = registry.findStage(st.type);
    if (!stypes[i]) {
      std::string hint = registry.findResource(st.type)
                             ? " ('" + st.type + "' is a resource type: it belongs under resources:)"
                             : text::didYouMean(st.type, stage_type_names);
      c.error(st.type_loc, "unknown stage type '" + st.type + "'" + hint + "; 'rhecs stages' lists the " +
                               std::to_string(stage_type_names.size()) + " known types");
    }
  }

  std::vector<PipelineStage> stages(s.stages.size());
  std::vector<std::vector<std::size_t>> sdeps(s.stages.size());
  std::vector<std::size_t> sources;
  for (std::size_t i = 0; i < s.stages.size(); ++i) {
    const spec::Node& st = s.stages[i];
    PipelineStage& ps = stages[i];
    ps.name = st.name;
    ps.loc = st.loc;
    ps.type = stypes[i];
    if (!ps.type) continue;
    const StageContract& contract = ps.type->contract;
    const std::string owner = stageOwner(st);
    ps.params = c.params(contract.params(), st.params, owner, st.loc);
    if (contract.isSource()) sources.push_back(i);

    std::vector<std::string> in_names;
    for (auto& p : contract.inputs()) in_names.push_back(p.name);
    std::set<std::string> connected;
    for (const Entry& e : st.inputs) {
      const PortSpec* port = contract.findInput(e.key);
      if (!port) {
        c.error(e.key_loc, owner + " has no input '" + e.key + "'" + text::didYouMean(e.key, in_names) +
                               "; inputs: " + text::join(in_names));
        continue;
      }
      connected.insert(e.key);
      const YAML::Node& n = e.value.node;
      std::string ref = n.IsScalar() ? n.Scalar() : "";
      auto dot = ref.find('.');
      if (dot == std::string::npos || dot == 0 || dot + 1 == ref.size()) {
        c.error(e.value.loc, "input '" + e.key + "' of " + owner + " must name an output as 'stage.port', got " +
                                 Checker::describe(n));
        continue;
      }
      std::string from = ref.substr(0, dot), from_port = ref.substr(dot + 1);
      auto it = stage_index.find(from);
      if (it == stage_index.end()) {
        std::string hint = c.resource_types.count(from) ? " ('" + from + "' is a resource: pass it as a parameter)"
                                                        : text::didYouMean(from, stage_names);
        c.error(e.value.loc, "input '" + e.key + "' of " + owner + ": no stage named '" + from + "'" + hint +
                                 "; stages: " + text::join(stage_names));
        continue;
      }
      if (it->second == i) {
        c.error(e.value.loc, "input '" + e.key + "' of " + owner + " is connected to the stage itself");
        continue;
      }
      const StageType* up = stypes[it->second];
      if (!up) continue;  // already reported: unknown type upstream
      const auto& outs = up->contract.outputs();
      auto out_it = std::find_if(outs.begin(), outs.end(), [&](auto& p) { return p.name == from_port; });
      if (out_it == outs.end()) {
        std::vector<std::string> out_names;
        for (auto& p : outs) out_names.push_back(p.name);
        c.error(e.value.loc, "input '" + e.key + "' of " + owner + ": stage '" + from + "' (" + up->contract.type() +
                                 ") has no output '" + from_port + "'" + text::didYouMean(from_port, out_names) +
                                 "; outputs: " + text::join(out_names));
        continue;
      }
      if (out_it->type != port->type) {
        c.error(e.value.loc, "input '" + e.key + "' of " + owner + " takes '" + port->type + "', but " + ref +
                                 " is '" + out_it->type + "'");
        continue;
      }
      if (isTruthType(port->type) && !contract.isEvaluation()) {
        c.error(e.value.loc, "input '" + e.key + "' of " + owner + " reads ground truth ('" + port->type +
                                 "'); only evaluation stages may");
        continue;
      }
      ps.inputs.push_back({e.key, it->second, from_port, static_cast<std::size_t>(out_it - outs.begin())});
      sdeps[i].push_back(it->second);
    }
    for (const PortSpec& p : contract.inputs())
      if (!p.optional && !connected.count(p.name))
        c.error(st.loc, owner + " needs input '" + p.name + "' (" + p.type + ": " + p.doc + "); connect it under in: as '" +
                            p.name + ": stage.port'");
    if (!contract.isSource() && ps.inputs.empty() && std::none_of(contract.inputs().begin(), contract.inputs().end(),
                                                                  [](auto& p) { return !p.optional; }))
      c.error(st.loc, owner + " has no connected input; only a source stage (one without inputs) runs on its own");
    std::set<std::size_t> upstream(sdeps[i].begin(), sdeps[i].end());
    if (upstream.size() > 8)
      c.error(st.loc, owner + " takes inputs from " + std::to_string(upstream.size()) +
                          " different stages; the engine joins at most 8 (merge some upstream first)");
    // inputs in contract order, whatever the order in the file
    std::sort(ps.inputs.begin(), ps.inputs.end(), [&](const InputBinding& a, const InputBinding& b) {
      auto pos = [&](const std::string& n) { return contract.findInput(n) - contract.inputs().data(); };
      return pos(a.port) < pos(b.port);
    });
  }
  bool all_typed = std::all_of(stypes.begin(), stypes.end(), [](auto* t) { return t != nullptr; });
  if (s.has_stages && all_typed && sources.size() != 1) {
    std::vector<std::string> names;
    for (auto i : sources) names.push_back(s.stages[i].name);
    c.error(sources.empty() ? s.root_loc : s.stages[sources[1]].loc,
            "a pipeline needs exactly one source stage (a stage without inputs, such as a camera), found " +
                std::to_string(sources.size()) + (names.empty() ? "" : ": " + text::join(names)));
  }
  std::vector<std::size_t> sorder, scycle;
  if (!topoOrder(sdeps, sorder, scycle)) {
    std::vector<std::string> path;
    for (auto it = scycle.rbegin(); it != scycle.rend(); ++it) path.push_back(s.stages[*it].name);
    c.error(s.stages[scycle.front()].loc, "the stages form a cycle: " + text::join(path, " -> ") +
                                              " (the loop through the world closes outside the graph, through a resource)");
  }
  pl.run = checkRun(s.run, c);

  PipelineLoad result;
  result.errors = std::move(errors);
  if (!result.errors.empty()) return result;

  for (auto i : rorder) pl.resources.push_back(std::move(resources[i]));
  // Topological order puts the (single) source first: it is the only stage without dependencies
  // among connected ones, and every other stage depends on something.
  std::stable_partition(sorder.begin(), sorder.end(), [&](std::size_t i) { return i == sources.front(); });
  std::vector<std::size_t> new_index(s.stages.size());
  for (std::size_t k = 0; k < sorder.size(); ++k) new_index[sorder[k]] = k;
  for (auto i : sorder) {
    PipelineStage ps = std::move(stages[i]);
    for (InputBinding& b : ps.inputs) b.from_stage = new_index[b.from_stage];
    pl.stages.push_back(std::move(ps));
  }
  result.pipeline = std::move(pl);
  return result;
}

}  // namespace

PipelineLoad loadPipelineText(const std::string& yaml_text, const std::string& display_name, const Registry& registry,
                              const std::vector<std::string>& overrides) {
  std::vector<Diagnostic> errors;
  spec::Spec s = spec::parse(yaml_text, display_name, errors);
  if (!errors.empty() && s.stages.empty() && s.resources.empty()) return {std::nullopt, std::move(errors)};
  spec::applyOverrides(s, overrides, errors);
  return check(s, registry, std::move(errors));
}

PipelineLoad loadPipelineFile(const std::string& path, const Registry& registry, const std::vector<std::string>& overrides) {
  std::ifstream in(path);
  if (!in) {
    PipelineLoad failed;
    Diagnostic d;
    d.loc.file = path;
    d.message = "cannot open the pipeline file";
    failed.errors.push_back(std::move(d));
    return failed;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return loadPipelineText(ss.str(), path, registry, overrides);
}

std::string toDot(const Pipeline& p) {
  std::ostringstream o;
  o << "digraph \"" << p.name << "\" {\n  rankdir=LR;\n  node [shape=record, fontname=\"Helvetica\"];\n";
  for (const PipelineResource& r : p.resources)
    o << "  \"res_" << r.name << "\" [shape=cylinder, label=\"" << r.name << "\\n" << r.type->contract.type() << "\"];\n";
  for (const PipelineStage& s : p.stages) {
    const StageContract& c = s.type->contract;
    o << "  \"" << s.name << "\" [label=\"" << s.name << "\\n" << c.type()
      << (c.isStateless() ? "" : "\\n(stateful)") << "\"];\n";
  }
  for (const PipelineStage& s : p.stages)
    for (const InputBinding& b : s.inputs) {
      const PipelineStage& from = p.stages[b.from_stage];
      const PortSpec* port = s.type->contract.findInput(b.port);
      o << "  \"" << from.name << "\" -> \"" << s.name << "\" [label=\"" << b.from_port << " → " << b.port << "\\n"
        << port->type << "\"];\n";
    }
  for (const PipelineStage& s : p.stages)
    for (const ParamSpec& ps : s.type->contract.params())
      if (ps.type == ParamType::Resource)
        o << "  \"res_" << std::get<std::string>(s.params.at(ps.name)) << "\" -> \"" << s.name
          << "\" [style=dashed, arrowhead=none, label=\"" << ps.name << "\"];\n";
  o << "}\n";
  return o.str();
}

}  // namespace rhecs
