// What `rhecs describe` and `rhecs stages` print: a stage's contract, gst-inspect style.
#include "describe.hpp"

#include <sstream>

namespace rhecs::app {

namespace {
std::string paramLine(const ParamSpec& p) {
  std::ostringstream o;
  o << "  " << p.name << "  (" << toString(p.type);
  if (p.type == ParamType::Resource) o << " of type " << p.resource_type;
  if (p.list_size) o << ", " << *p.list_size << " values" << (p.list_may_be_empty ? " or none" : "");
  o << ")\n      " << p.doc << "\n";
  o << "      default: ";
  if (p.default_value) o << "'" << formatValue(*p.default_value) << "'";
  else o << "(required)";
  if (p.min || p.max) {
    o << "   range: [" << (p.min ? formatValue(*p.min) : "-inf") << ", " << (p.max ? formatValue(*p.max) : "inf") << "]";
  }
  if (!p.unit.empty()) o << "   unit: " << p.unit;
  if (!p.choices.empty()) {
    o << "   choices:";
    for (auto& c : p.choices) o << " " << c;
  }
  if (!p.feature_on.empty()) o << "   a feature reaching input '" << p.feature_on << "'";
  o << "\n";
  return o.str();
}

std::string portLine(const PortSpec& p) {
  std::ostringstream o;
  const std::string type = p.type_param.empty() ? p.type : "the type parameter '" + p.type_param + "' names";
  o << "  " << p.name << "  <" << type << ">" << (p.optional ? "  optional" : "") << "\n      " << p.doc << "\n";
  if (!p.names_param.empty()) o << "      carries one point, named by parameter '" << p.names_param << "'\n";
  if (!p.names_from.empty())
    o << "      carries the names that reach " << (p.names_from[0] == "*" ? std::string("its inputs") : p.names_from[0]) << "\n";
  return o.str();
}

std::string rulesOf(const StageContract& c) {
  std::ostringstream o;
  for (const ParamOrder& r : c.orders()) o << "  " << r.lesser << " <= " << r.greater << "\n";
  if (c.hasDistinctNames()) o << "  no feature name may arrive on two inputs\n";
  return o.str();
}

const char* worldRole(WorldRole w) {
  switch (w) {
    case WorldRole::Senses: return "senses the physical world: with a stage that acts on it, frames run one at a time\n";
    case WorldRole::Acts: return "acts on the physical world: with a stage that senses it, frames run one at a time\n";
    case WorldRole::None: break;
  }
  return "";
}
}  // namespace

std::string describeStage(const StageType& t) {
  const StageContract& c = t.contract;
  std::ostringstream o;
  o << "Stage " << c.type() << "\n  " << c.doc() << "\n\n";
  o << "Plugin:    " << t.origin << "\n";
  o << "Kind:      " << (c.isSource() ? "source (starts every frame)" : c.outputs().empty() ? "sink" : "filter") << "\n";
  o << "Execution: " << (c.isStateless() ? "stateless: frames may run in parallel" : "stateful: one frame at a time, in frame order")
    << "\n";
  if (c.world() != WorldRole::None) o << "World:     " << worldRole(c.world());
  o << "\nInputs:\n";
  if (c.inputs().empty() && c.repeatedInputs().empty()) o << "  (none)\n";
  for (auto& p : c.inputs()) o << portLine(p);
  for (auto& r : c.repeatedInputs())
    o << "  " << r.prefix << "0 .. " << r.prefix << "<" << r.count_param << " - 1>  <" << r.type << ">  one per parameter '"
      << r.count_param << "'\n      " << r.doc << "\n";
  o << "  (any optional input may take the previous frame's value: 'stage.port@prev')\n";
  o << "\nOutputs:\n";
  if (c.outputs().empty()) o << "  (none)\n";
  for (auto& p : c.outputs()) o << portLine(p);
  o << "\nParameters:\n";
  if (c.params().empty()) o << "  (none)\n";
  for (auto& p : c.params()) o << paramLine(p);
  if (const std::string rules = rulesOf(c); !rules.empty()) o << "\nRules (checked by validate):\n" << rules;
  return o.str();
}

std::string describeResource(const ResourceType& t) {
  std::ostringstream o;
  o << "Resource " << t.contract.type() << "\n  " << t.contract.doc() << "\n\nPlugin:    " << t.origin << "\n";
  if (!t.contract.provided().empty()) {
    o << "Provides: ";
    for (auto& p : t.contract.provided()) o << " " << p;
    o << "\n";
  }
  o << "\nParameters:\n";
  if (t.contract.params().empty()) o << "  (none)\n";
  for (auto& p : t.contract.params()) o << paramLine(p);
  if (!t.contract.orders().empty()) o << "\nRules (checked by validate):\n";
  for (const ParamOrder& r : t.contract.orders()) o << "  " << r.lesser << " <= " << r.greater << "\n";
  return o.str();
}

std::string describeLoadReport(const PluginLoadReport& r, bool verbose) {
  std::ostringstream o;
  if (verbose) {
    o << "Plugin search path (in order):\n";
    for (auto& d : r.search_dirs) {
      bool missing = std::find(r.missing_dirs.begin(), r.missing_dirs.end(), d) != r.missing_dirs.end();
      o << "  " << d << (missing ? "   (does not exist)" : "") << "\n";
    }
    o << "Files:\n";
    for (auto& f : r.files) {
      o << "  " << f.path << ": " << (f.loaded ? "loaded plugin '" + f.plugin_name + "'" : std::string("NOT LOADED")) << "\n";
      for (auto& t : f.types) o << "      + " << t << "\n";
      for (auto& p : f.problems) o << "      ! " << p << "\n";
    }
    if (r.files.empty()) o << "  (no .so files found)\n";
  } else {
    for (auto& f : r.files)
      for (auto& p : f.problems) o << "warning: " << f.path << ": " << p << "\n";
  }
  return o.str();
}

}  // namespace rhecs::app
