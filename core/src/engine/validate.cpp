// Checking a parsed pipeline against the registry's contracts, and building the Pipeline plan.
// Every problem found is reported (not just the first), each at its place in the file.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <set>
#include <tuple>
#include <sstream>

#include "pipeline_spec.hpp"
#include "rhecs/engine/pipeline.hpp"
#include "rhecs/text_file.hpp"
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
    const std::optional<double> v = text::parseNumber(s);
    if (v) out = *v;
    return v.has_value();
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
      case ParamType::DoubleList: return convertList(p, v, what);
      case ParamType::Resource: return convertResource(p, v, what);
    }
    return std::nullopt;
  }

  std::optional<ParamValue> convertList(const ParamSpec& p, const Value& v, const std::string& what) {
    const YAML::Node& n = v.node;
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
    if (ok && p.list_size && out.size() != *p.list_size && !(p.list_may_be_empty && out.empty())) {
      error(v.loc, what + " expects exactly " + std::to_string(*p.list_size) + " numbers" +
                       (p.list_may_be_empty ? " (or none)" : "") + ", got " + std::to_string(out.size()));
      ok = false;
    }
    if (!ok) return std::nullopt;
    return out;
  }

  std::optional<ParamValue> convertResource(const ParamSpec& p, const Value& v, const std::string& what) {
    const YAML::Node& n = v.node;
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

RunOptions checkRun(const std::vector<Entry>& run, Checker& c) {
  RunOptions r;
  const std::vector<std::string> keys = {"frames", "max_in_flight", "clock", "rate_hz", "wake_ahead_us"};
  for (const Entry& e : run) {
    const YAML::Node& n = e.value.node;
    std::int64_t i;
    double d;
    if (e.key == "frames") {
      if (n.IsScalar() && Checker::parseInt(n.Scalar(), i) && i >= 0) r.frames = static_cast<std::uint64_t>(i);
      else c.error(e.value.loc, "run.frames expects a whole number >= 0 (0: until a stage ends the run), got " + Checker::describe(n));
    } else if (e.key == "max_in_flight") {
      if (n.IsScalar() && Checker::parseInt(n.Scalar(), i) && i >= 1 && i <= 64) r.max_in_flight = static_cast<int>(i), r.max_in_flight_loc = e.value.loc;
      else c.error(e.value.loc, "run.max_in_flight expects a whole number in [1, 64], got " + Checker::describe(n));
    } else if (e.key == "clock") {
      if (n.IsScalar() && n.Scalar() == "simulated") r.clock = ClockKind::Simulated;
      else if (n.IsScalar() && n.Scalar() == "realtime") r.clock = ClockKind::Realtime;
      else if (n.IsScalar() && n.Scalar() == "source") r.clock = ClockKind::Source;
      else {
        std::string got = n.IsScalar() ? n.Scalar() : "";
        c.error(e.value.loc, "run.clock expects 'simulated', 'realtime' or 'source', got " + Checker::describe(n) +
                                 text::didYouMean(got, {"simulated", "realtime", "source"}));
      }
    } else if (e.key == "rate_hz") {
      // A frame at least every 1000 s: the clock's arithmetic (frame × period in nanoseconds) then
      // stays far from overflow for any run a machine can do.
      if (n.IsScalar() && Checker::parseDouble(n.Scalar(), d) && d >= 0.001 && d <= 100000) r.rate_hz = d;
      else c.error(e.value.loc, "run.rate_hz expects a number in [0.001, 100000] Hz, got " + Checker::describe(n));
    } else if (e.key == "wake_ahead_us") {
      if (n.IsScalar() && Checker::parseDouble(n.Scalar(), d) && d >= 0) r.wake_ahead_us = d, r.wake_ahead_loc = e.value.loc;
      else c.error(e.value.loc, "run.wake_ahead_us expects a number of microseconds >= 0 (0: off), got " + Checker::describe(n));
    } else {
      c.error(e.key_loc, "unknown run option '" + e.key + "'; valid: " + text::join(keys) + text::didYouMean(e.key, keys));
    }
  }
  // Rules between options, checked once all are read (a --set may give either).
  const double period_us = 1e6 / r.rate_hz;
  if (r.wake_ahead_us > 0 && r.clock != ClockKind::Realtime)
    c.error(r.wake_ahead_loc, "run.wake_ahead_us applies to clock: realtime only (there is no tick to wake ahead of)");
  else if (r.wake_ahead_us >= period_us)
    c.error(r.wake_ahead_loc, "run.wake_ahead_us is " + text::formatNumber(r.wake_ahead_us) + " us, but a frame lasts " +
                                  text::formatNumber(period_us) + " us at run.rate_hz: it must be shorter (the threads would never rest)");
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

/// The pipeline plan built from a parsed spec, one concern per step; every step reports each
/// problem at its place in the file and goes on, so that one validate lists them all.
struct Plan {
  spec::Spec& s;
  const Registry& registry;
  Checker& c;
  std::vector<const ResourceType*> rtypes;
  std::vector<PipelineResource> resources;
  std::vector<std::size_t> rorder;
  std::map<std::string, std::size_t, std::less<>> stage_index;
  std::vector<std::string> stage_names;
  std::vector<const StageType*> stypes;
  std::vector<PipelineStage> stages;
  std::vector<std::vector<std::size_t>> sdeps;  // this frame's upstream stages (feedback edges aside)
  std::vector<std::size_t> sources, sorder;
  bool ordered = false;
  std::string one_frame_why;  // why frames must run one at a time; empty: they need not

  Plan(spec::Spec& spec, const Registry& r, Checker& checker) : s(spec), registry(r), c(checker) {}

  void resourceTypes();
  void resourceParams();
  void stageTypes();
  void stageParams(std::size_t i);  // first for every stage: a port typed by a parameter is known downstream
  void stage(std::size_t i);
  std::optional<InputBinding> bind(std::size_t i, const Entry& e, const PortSpec& port, const std::string& owner);
  void orderStages();
  void featureNames();
  void oneFrameAtATime(RunOptions& run);
  PipelineLoad build(std::vector<Diagnostic>& errors, RunOptions run);
};

std::string ownerOf(const spec::Node& n, bool stage) {
  return std::string(stage ? "stage '" : "resource '") + n.name + "' (" + n.type + ")";
}

/// Where an entry's value is in the file, or (not given: a default) the node itself.
SourceLoc entryLoc(const std::vector<Entry>& entries, const std::string& key, const SourceLoc& node) {
  for (const Entry& e : entries)
    if (e.key == key) return e.value.loc;
  return node;
}
SourceLoc paramLoc(const spec::Node& n, const std::string& param) { return entryLoc(n.params, param, n.loc); }
SourceLoc inputLoc(const spec::Node& n, const std::string& input) { return entryLoc(n.inputs, input, n.loc); }

/// Of two values' places, the one given last: a --set override after the file, a value after a default.
const SourceLoc& laterOf(const SourceLoc& a, const SourceLoc& b, const SourceLoc& node) {
  auto rank = [&](const SourceLoc& l) {
    const bool defaulted = l.file == node.file && l.line == node.line && l.col == node.col;
    return std::tuple(defaulted ? 0 : l.line == 0 ? 2 : 1, l.line, l.col);
  };
  return rank(a) >= rank(b) ? a : b;
}

/// The contract's rules between parameters (min ≤ max), reported at the value given last.
void checkOrders(const std::vector<ParamOrder>& orders, const std::map<std::string, ParamValue, std::less<>>& values,
                 const spec::Node& n, const std::string& owner, Checker& c) {
  for (const ParamOrder& o : orders) {
    const auto a = values.find(o.lesser), b = values.find(o.greater);
    if (a == values.end() || b == values.end() || numericValue(a->second) <= numericValue(b->second)) continue;
    c.error(laterOf(paramLoc(n, o.lesser), paramLoc(n, o.greater), n.loc),
            owner + ": " + o.lesser + " (" + formatValue(a->second) + ") must not exceed " + o.greater + " (" +
                formatValue(b->second) + ")");
  }
}

void Plan::resourceTypes() {
  const std::vector<std::string> names = registry.resourceTypes();
  rtypes.assign(s.resources.size(), nullptr);
  for (std::size_t i = 0; i < s.resources.size(); ++i) {
    const spec::Node& r = s.resources[i];
    c.resource_types[r.name] = "";
    if (!r.has_type) continue;
    rtypes[i] = registry.findResource(r.type);
    if (rtypes[i]) {
      c.resource_types[r.name] = r.type;
      c.resource_contracts[r.name] = &rtypes[i]->contract;
      continue;
    }
    std::string hint = registry.findStage(r.type) ? " ('" + r.type + "' is a stage type: it belongs under stages:)"
                                                  : text::didYouMean(r.type, names);
    c.error(r.type_loc, "unknown resource type '" + r.type + "'" + hint + "; resource types: " + text::join(names) +
                            " (see 'rhecs stages -v' for plugins that failed to load)");
  }
}

void Plan::resourceParams() {
  std::vector<std::vector<std::size_t>> rdeps(s.resources.size());
  resources.resize(s.resources.size());
  for (std::size_t i = 0; i < s.resources.size(); ++i) {
    const spec::Node& r = s.resources[i];
    resources[i].name = r.name;
    resources[i].loc = r.loc;
    resources[i].type = rtypes[i];
    if (!rtypes[i]) continue;
    const std::string owner = ownerOf(r, false);
    resources[i].params = c.params(rtypes[i]->contract.params(), r.params, owner, r.loc);
    checkOrders(rtypes[i]->contract.orders(), resources[i].params, r, owner, c);
    for (const ParamSpec& p : rtypes[i]->contract.params()) {
      auto it = resources[i].params.find(p.name);
      if (p.type != ParamType::Resource || it == resources[i].params.end()) continue;
      for (std::size_t j = 0; j < s.resources.size(); ++j)
        if (s.resources[j].name == std::get<std::string>(it->second)) rdeps[i].push_back(j);
    }
  }
  std::vector<std::size_t> cycle;
  if (topoOrder(rdeps, rorder, cycle)) return;
  std::vector<std::string> path;
  for (auto v : cycle) path.push_back(s.resources[v].name);
  c.error(s.resources[cycle.front()].loc, "resources refer to each other in a cycle: " + text::join(path, " -> "));
}

void Plan::stageTypes() {
  const std::vector<std::string> names = registry.stageTypes();
  stypes.assign(s.stages.size(), nullptr);
  for (std::size_t i = 0; i < s.stages.size(); ++i) {
    const spec::Node& st = s.stages[i];
    stage_index[st.name] = i;
    stage_names.push_back(st.name);
    if (!st.has_type || (stypes[i] = registry.findStage(st.type))) continue;
    std::string hint = registry.findResource(st.type) ? " ('" + st.type + "' is a resource type: it belongs under resources:)"
                                                      : text::didYouMean(st.type, names);
    c.error(st.type_loc, "unknown stage type '" + st.type + "'" + hint + "; 'rhecs stages' lists the " +
                             std::to_string(names.size()) + " known types");
  }
  stages.resize(s.stages.size());
  sdeps.resize(s.stages.size());
}

std::optional<InputBinding> Plan::bind(std::size_t i, const Entry& e, const PortSpec& port, const std::string& owner) {
  const YAML::Node& n = e.value.node;
  const std::string what = "input '" + e.key + "' of " + owner;
  std::string ref = n.IsScalar() ? n.Scalar() : "";
  InputBinding b;
  b.port = e.key;
  if (const auto at = ref.find('@'); at != std::string::npos) {
    if (ref.substr(at) != "@prev") {
      c.error(e.value.loc, what + ": unknown delay '" + ref.substr(at) + "'; '@prev' takes the output of the previous frame");
      return std::nullopt;
    }
    b.previous_frame = true;
    ref.resize(at);
  }
  const auto dot = ref.find('.');
  if (dot == std::string::npos || dot == 0 || dot + 1 == ref.size()) {
    c.error(e.value.loc, what + " must name an output as 'stage.port' (or 'stage.port@prev'), got " + Checker::describe(n));
    return std::nullopt;
  }
  const std::string from = ref.substr(0, dot), from_port = ref.substr(dot + 1);
  const auto it = stage_index.find(from);
  if (it == stage_index.end()) {
    std::string hint = c.resource_types.count(from) ? " ('" + from + "' is a resource: pass it as a parameter)"
                                                    : text::didYouMean(from, stage_names);
    c.error(e.value.loc, what + ": no stage named '" + from + "'" + hint + "; stages: " + text::join(stage_names));
    return std::nullopt;
  }
  if (it->second == i && !b.previous_frame) {
    c.error(e.value.loc, what + " is connected to the stage itself (its previous frame's output is 'stage.port@prev')");
    return std::nullopt;
  }
  const StageType* up = stypes[it->second];
  if (!up) return std::nullopt;  // already reported: unknown type upstream
  const auto& outs = stages[it->second].contract.outputs();  // resolved: with the types its parameters name
  const auto out = std::find_if(outs.begin(), outs.end(), [&](auto& p) { return p.name == from_port; });
  if (out == outs.end()) {
    std::vector<std::string> names;
    for (auto& p : outs) names.push_back(p.name);
    c.error(e.value.loc, what + ": stage '" + from + "' (" + up->contract.type() + ") has no output '" + from_port + "'" +
                             text::didYouMean(from_port, names) + "; outputs: " + text::join(names));
    return std::nullopt;
  }
  if (port.type.empty() || out->type.empty()) return std::nullopt;  // typed by a parameter in error: reported there
  if (out->type != port.type) {
    c.error(e.value.loc, what + " takes '" + port.type + "', but " + ref + " is '" + out->type + "'");
    return std::nullopt;
  }
  if (isTruthType(port.type) && !stages[i].contract.isEvaluation()) {
    c.error(e.value.loc, what + " reads ground truth ('" + port.type + "'); only evaluation stages may");
    return std::nullopt;
  }
  if (b.previous_frame && !port.optional) {
    c.error(e.value.loc, what + " is fed back from the previous frame (@prev), which is empty on the first frame: only an "
                                "optional input can take it, and '" + e.key + "' is required");
    return std::nullopt;
  }
  b.from_stage = it->second, b.from_port = from_port, b.from_output = static_cast<std::size_t>(out - outs.begin());
  return b;
}

void Plan::stageParams(std::size_t i) {
  const spec::Node& st = s.stages[i];
  PipelineStage& ps = stages[i];
  ps.name = st.name;
  ps.loc = st.loc;
  ps.type = stypes[i];
  if (!ps.type) return;
  const std::string owner = ownerOf(st, true);
  ps.params = c.params(ps.type->contract.params(), st.params, owner, st.loc);
  checkOrders(ps.type->contract.orders(), ps.params, st, owner, c);
  ps.contract = ps.type->contract.resolved(ps.params);
}

void Plan::stage(std::size_t i) {
  const spec::Node& st = s.stages[i];
  PipelineStage& ps = stages[i];
  if (!ps.type) return;
  const std::string owner = ownerOf(st, true);
  const StageContract& contract = ps.contract;
  if (contract.isSource()) sources.push_back(i);
  for (const RepeatedPortSpec& r : contract.repeatedInputs())
    if (!ps.params.count(r.count_param)) return;  // its count is in error (reported): its ports are not known
  if (contract.inputs().size() > 32)
    c.error(paramLoc(st, contract.repeatedInputs().empty() ? "" : contract.repeatedInputs()[0].count_param),
            owner + " has " + std::to_string(contract.inputs().size()) + " inputs; the engine takes at most 32");
  std::vector<std::string> in_names;
  for (auto& p : contract.inputs()) in_names.push_back(p.name);
  for (const Entry& e : st.inputs) {
    const PortSpec* port = contract.findInput(e.key);
    if (!port) {
      c.error(e.key_loc, owner + " has no input '" + e.key + "'" + text::didYouMean(e.key, in_names) + "; inputs: " +
                             (in_names.empty() ? "(none)" : text::join(in_names)));
    } else if (auto b = bind(i, e, *port, owner)) {
      if (!b->previous_frame) sdeps[i].push_back(b->from_stage);
      ps.inputs.push_back(std::move(*b));
    }
  }
  for (const PortSpec& p : contract.inputs())
    if (!p.optional && std::none_of(st.inputs.begin(), st.inputs.end(), [&](const Entry& e) { return e.key == p.name; }))
      c.error(st.loc, owner + " needs input '" + p.name + "' (" + p.type + ": " + p.doc + "); connect it under in: as '" +
                          p.name + ": stage.port'");
  const bool this_frame = std::any_of(st.inputs.begin(), st.inputs.end(), [](const Entry& e) {
    return !e.value.node.IsScalar() || e.value.node.Scalar().find("@prev") == std::string::npos;
  });
  if (!contract.isSource() && !this_frame && !st.inputs.empty())
    c.error(st.loc, owner + " takes all its inputs from the previous frame (@prev); it needs one from this frame to run on");
  else if (!contract.isSource() && ps.inputs.empty() &&
           std::none_of(contract.inputs().begin(), contract.inputs().end(), [](auto& p) { return !p.optional; }))
    c.error(st.loc, owner + " has no connected input; only a source stage (one without inputs) runs on its own");
  if (std::set<std::size_t> up(sdeps[i].begin(), sdeps[i].end()); up.size() > 8)
    c.error(st.loc, owner + " takes inputs from " + std::to_string(up.size()) +
                        " different stages; the engine joins at most 8 (merge some upstream first)");
  std::sort(ps.inputs.begin(), ps.inputs.end(), [&](const InputBinding& a, const InputBinding& b) {
    return contract.findInput(a.port) < contract.findInput(b.port);  // contract order, whatever the file's
  });
}

void Plan::orderStages() {
  const bool all_typed = std::all_of(stypes.begin(), stypes.end(), [](auto* t) { return t != nullptr; });
  if (s.has_stages && all_typed && sources.size() != 1) {
    std::vector<std::string> names;
    for (auto i : sources) names.push_back(s.stages[i].name);
    c.error(sources.empty() ? s.root_loc : s.stages[sources[1]].loc,
            "a pipeline needs exactly one source stage (a stage without inputs, such as a camera), found " +
                std::to_string(sources.size()) + (names.empty() ? "" : ": " + text::join(names)));
  }
  std::vector<std::size_t> cycle;
  ordered = topoOrder(sdeps, sorder, cycle);
  if (ordered) return;
  std::vector<std::string> path;
  for (auto it = cycle.rbegin(); it != cycle.rend(); ++it) path.push_back(s.stages[*it].name);
  c.error(s.stages[cycle.front()].loc, "the stages form a cycle: " + text::join(path, " -> ") +
                                           " (a loop needs a feedback edge: take one input as 'stage.port@prev', the "
                                           "previous frame's value)");
}

using Names = std::optional<std::vector<std::string>>;  // nullopt: not known

/// The names each stage's outputs carry (declared by the contracts: a detector's `feature`
/// parameter, a pass-through's inputs), in graph order; then the rules that read them: no name
/// twice into a merge, and a parameter naming a feature finds it on its input.
void Plan::featureNames() {
  std::vector<std::vector<Names>> out(stages.size());
  auto namesOn = [&](const PipelineStage& ps, const std::string& input) -> Names {
    for (const InputBinding& b : ps.inputs)
      if (b.port == input) return b.previous_frame ? Names{} : out[b.from_stage][b.from_output];
    return std::vector<std::string>{};  // not connected: nothing arrives
  };
  for (std::size_t i : sorder) {
    const PipelineStage& ps = stages[i];
    const spec::Node& st = s.stages[i];
    const std::string owner = ownerOf(st, true);
    std::map<std::string, std::string> first_on;  // name → the input it came in on
    for (const PortSpec& in : ps.contract.inputs()) {
      const Names n = namesOn(ps, in.name);
      if (!ps.contract.hasDistinctNames() || !n) continue;
      for (const std::string& name : *n)
        if (auto [at, added] = first_on.emplace(name, in.name); !added)
          c.error(inputLoc(st, in.name), owner + ": inputs '" + at->second + "' and '" + in.name +
                                                    "' both carry a feature named '" + name + "'; names must differ");
    }
    for (const ParamSpec& p : ps.contract.params()) {
      if (p.feature_on.empty()) continue;
      const Names n = namesOn(ps, p.feature_on);
      const std::string& value = std::get<std::string>(ps.params.at(p.name));
      if (n && !n->empty() && std::find(n->begin(), n->end(), value) == n->end())
        c.error(paramLoc(st, p.name), "parameter '" + p.name + "' of " + owner + ": no feature named '" + value +
                                          "' reaches input '" + p.feature_on + "' (it carries " + text::join(*n) + ")" +
                                          text::didYouMean(value, *n));
    }
    for (const PortSpec& o : ps.contract.outputs()) {
      Names names;
      if (!o.names_param.empty()) names = std::vector<std::string>{std::get<std::string>(ps.params.at(o.names_param))};
      if (!o.names_from.empty()) {
        names.emplace();
        for (const PortSpec& in : ps.contract.inputs()) {
          if (o.names_from[0] != "*" && std::find(o.names_from.begin(), o.names_from.end(), in.name) == o.names_from.end()) continue;
          const Names n = namesOn(ps, in.name);
          if (!n) {
            names.reset();
            break;
          }
          names->insert(names->end(), n->begin(), n->end());
        }
      }
      out[i].push_back(std::move(names));
    }
  }
}

/// The stages of a pipeline that sense (or act on) the world, by name.
std::vector<std::string> stagesThat(WorldRole role, const std::vector<PipelineStage>& stages) {
  std::vector<std::string> names;
  for (const PipelineStage& ps : stages)
    if (ps.type && ps.contract.world() == role) names.push_back(ps.name);
  return names;
}

/// A feedback edge, or stages that sense and act on the world, need each frame to end before the
/// next begins: run.max_in_flight above 1 is refused where it was given.
void Plan::oneFrameAtATime(RunOptions& run) {
  std::vector<std::string> edges;
  for (const PipelineStage& ps : stages)
    for (const InputBinding& b : ps.inputs)
      if (b.previous_frame) edges.push_back(ps.name + "." + b.port + " <- " + stages[b.from_stage].name + "." + b.from_port + "@prev");
  const std::vector<std::string> sensing = stagesThat(WorldRole::Senses, stages), acting = stagesThat(WorldRole::Acts, stages);
  std::string why;
  if (!edges.empty()) why = "the graph has a feedback edge (" + text::join(edges) + ")";
  if (!sensing.empty() && !acting.empty())
    why += (why.empty() ? "" : ", and ") + std::string("the loop closes through the world (") + text::join(acting, " and ") +
           (acting.size() > 1 ? " act" : " acts") + " on what " + text::join(sensing, " and ") +
           (sensing.size() > 1 ? " sense)" : " senses)");
  if (!why.empty() && run.max_in_flight > 1)
    c.error(run.max_in_flight_loc, "run.max_in_flight is " + std::to_string(run.max_in_flight) + ", but " + why +
                                       ": a frame must end before the next begins; use 1 (or leave it out)");
  one_frame_why = why;
}

PipelineLoad Plan::build(std::vector<Diagnostic>& errors, RunOptions run) {
  PipelineLoad result;
  result.errors = std::move(errors);
  if (!result.errors.empty()) return result;
  Pipeline pl;
  pl.file = s.file;
  pl.name = s.name;
  if (pl.name.empty()) pl.name = std::filesystem::path(s.file).stem().string();
  pl.run = std::move(run);
  pl.one_frame_at_a_time = one_frame_why;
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

PipelineLoad check(spec::Spec& s, const Registry& registry, std::vector<Diagnostic> errors) {
  Checker c{registry, errors, {}, {}};
  Plan plan(s, registry, c);
  plan.resourceTypes();
  plan.resourceParams();
  plan.stageTypes();
  for (std::size_t i = 0; i < s.stages.size(); ++i) plan.stageParams(i);
  for (std::size_t i = 0; i < s.stages.size(); ++i) plan.stage(i);
  plan.orderStages();
  if (plan.ordered && errors.empty()) plan.featureNames();
  RunOptions run = checkRun(s.run, c);
  plan.oneFrameAtATime(run);
  return plan.build(errors, std::move(run));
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
  const TextFile file = readTextFile(path);
  if (!file.ok()) {
    PipelineLoad failed;
    Diagnostic d;  // built field by field: GCC 12 misreads the nested braces (-Wmaybe-uninitialized)
    d.loc.file = path;
    d.message = "cannot load the pipeline file: " + file.error;
    failed.errors.push_back(std::move(d));
    return failed;
  }
  return loadPipelineText(file.text, path, registry, overrides);
}

std::string toDot(const Pipeline& p) {
  std::ostringstream o;
  o << "digraph \"" << p.name << "\" {\n  rankdir=LR;\n  node [shape=record, fontname=\"Helvetica\"];\n";
  for (const PipelineResource& r : p.resources)
    o << "  \"res_" << r.name << "\" [shape=cylinder, label=\"" << r.name << "\\n" << r.type->contract.type() << "\"];\n";
  for (const PipelineStage& s : p.stages)
    o << "  \"" << s.name << "\" [label=\"" << s.name << "\\n" << s.contract.type() << (s.contract.isStateless() ? "" : "\\n(stateful)")
      << "\"];\n";
  for (const PipelineStage& s : p.stages)
    for (const InputBinding& b : s.inputs) {
      o << "  \"" << p.stages[b.from_stage].name << "\" -> \"" << s.name << "\" [label=\"" << b.from_port << " → " << b.port
        << (b.previous_frame ? " @prev" : "") << "\\n" << s.contract.findInput(b.port)->type << "\"";
      // A feedback edge: dashed, and not allowed to rank its source before its target.
      o << (b.previous_frame ? ", style=dashed, constraint=false" : "") << "];\n";
    }
  for (const std::string& actor : stagesThat(WorldRole::Acts, p.stages))  // the loop through the world
    for (const std::string& sensor : stagesThat(WorldRole::Senses, p.stages))
      o << "  \"" << actor << "\" -> \"" << sensor << "\" [style=dotted, constraint=false, label=\"through the world\\n(next frame)\"];\n";
  for (const PipelineStage& s : p.stages)
    for (const ParamSpec& ps : s.contract.params())
      if (ps.type == ParamType::Resource)
        o << "  \"res_" << std::get<std::string>(s.params.at(ps.name)) << "\" -> \"" << s.name
          << "\" [style=dashed, arrowhead=none, color=gray, label=\"" << ps.name << "\"];\n";
  o << "}\n";
  return o.str();
}

}  // namespace rhecs
