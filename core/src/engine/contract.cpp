#include "rhecs/engine/contract.hpp"

#include <algorithm>
#include <cctype>
#include <set>

#include "rhecs/engine/stage.hpp"
#include "text.hpp"

namespace rhecs {

std::string toString(ParamType type) {
  switch (type) {
    case ParamType::Bool: return "bool";
    case ParamType::Int: return "int";
    case ParamType::Double: return "double";
    case ParamType::String: return "string";
    case ParamType::DoubleList: return "double list";
    case ParamType::Resource: return "resource";
  }
  return "?";
}

double numericValue(const ParamValue& v) {
  if (auto* i = std::get_if<std::int64_t>(&v)) return static_cast<double>(*i);
  if (auto* d = std::get_if<double>(&v)) return *d;
  return 0;
}

std::string formatValue(const ParamValue& value) {
  struct Visitor {
    std::string operator()(bool b) const { return b ? "true" : "false"; }
    std::string operator()(std::int64_t i) const { return std::to_string(i); }
    std::string operator()(double d) const { return text::formatNumber(d); }
    std::string operator()(const std::string& s) const { return s; }
    std::string operator()(const std::vector<double>& l) const {
      std::string out = "[";
      for (std::size_t i = 0; i < l.size(); ++i) out += (i ? ", " : "") + text::formatNumber(l[i]);
      return out + "]";
    }
  };
  return std::visit(Visitor{}, value);
}

const PortSpec* StageContract::findInput(std::string_view name) const {
  for (const PortSpec& p : inputs_)
    if (p.name == name) return &p;
  return nullptr;
}

const PortSpec* StageContract::findOutput(std::string_view name) const {
  for (const PortSpec& p : outputs_)
    if (p.name == name) return &p;
  return nullptr;
}

StageContract& StageContract::namedBy(std::string param) {
  if (outputs_.empty()) throw std::logic_error("contract: namedBy() needs an output before it");
  outputs_.back().names_param = std::move(param);
  return *this;
}

StageContract& StageContract::namesFrom(std::initializer_list<const char*> inputs) {
  if (outputs_.empty()) throw std::logic_error("contract: namesFrom() needs an output before it");
  auto& from = outputs_.back().names_from;
  if (inputs.size() == 0) from.push_back("*");
  for (const char* i : inputs) from.emplace_back(i);
  return *this;
}

StageContract StageContract::resolved(const std::map<std::string, ParamValue, std::less<>>& params) const {
  StageContract c = *this;  // keeps repeated_: a stage with repeated inputs is no source, whatever its count
  for (const RepeatedPortSpec& r : repeated_) {
    const auto it = params.find(r.count_param);
    const auto* n = it == params.end() ? nullptr : std::get_if<std::int64_t>(&it->second);
    for (std::int64_t i = 0; n && i < *n; ++i)
      c.inputs_.push_back({r.prefix + std::to_string(i), r.type, r.doc, false, {}, {}, {}});
  }
  for (auto* ports : {&c.inputs_, &c.outputs_})
    for (PortSpec& port : *ports) {
      if (port.type_param.empty()) continue;
      const auto it = params.find(port.type_param);
      const auto* type = it == params.end() ? nullptr : std::get_if<std::string>(&it->second);
      port.type = type ? *type : std::string();
    }
  return c;
}

namespace {

bool isDottedName(const std::string& s) {
  if (s.empty() || s.front() == '.' || s.back() == '.' || s.find('.') == std::string::npos) return false;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.')) return false;
  return true;
}

bool isIdentifier(const std::string& s) {
  if (s.empty() || std::isdigit(static_cast<unsigned char>(s[0]))) return false;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) return false;
  return true;
}

void checkParams(const std::vector<ParamSpec>& params, std::vector<std::string>& problems) {
  std::set<std::string> seen;
  for (const ParamSpec& p : params) {
    if (!isIdentifier(p.name)) problems.push_back("parameter name '" + p.name + "' is not an identifier");
    if (!seen.insert(p.name).second) problems.push_back("parameter '" + p.name + "' declared twice");
    if (p.min && p.max && *p.min > *p.max) problems.push_back("parameter '" + p.name + "': min > max");
    if (!p.default_value) continue;
    auto outside = [&](double v) { return (p.min && v < *p.min) || (p.max && v > *p.max); };
    const ParamValue& d = *p.default_value;
    bool bad = false;
    if (auto* i = std::get_if<std::int64_t>(&d)) bad = outside(static_cast<double>(*i));
    if (auto* x = std::get_if<double>(&d)) bad = outside(*x);
    if (auto* l = std::get_if<std::vector<double>>(&d)) {
      for (double v : *l) bad = bad || outside(v);
      if (p.list_size && l->size() != *p.list_size && !(p.list_may_be_empty && l->empty())) bad = true;
    }
    if (auto* s = std::get_if<std::string>(&d); s && !p.choices.empty()) {
      bad = true;
      for (auto& c : p.choices) bad = bad && c != *s;
    }
    if (bad) problems.push_back("parameter '" + p.name + "': default " + formatValue(d) + " is not valid by its own range/choices");
  }
}

template <class Contract>
void checkOrders(const Contract& c, std::vector<std::string>& problems) {
  for (const ParamOrder& o : c.orders()) {
    const ParamSpec *a = c.findParam(o.lesser), *b = c.findParam(o.greater);
    const auto numeric = [](const ParamSpec* p) { return p && (p->type == ParamType::Int || p->type == ParamType::Double); };
    if (!numeric(a) || !numeric(b)) {
      problems.push_back("rule " + o.lesser + " <= " + o.greater + ": both must be declared numeric parameters");
      continue;
    }
    if (a->default_value && b->default_value && numericValue(*a->default_value) > numericValue(*b->default_value))
      problems.push_back("rule " + o.lesser + " <= " + o.greater + ": the defaults break it");
  }
}

void checkPorts(const StageContract& c, const std::vector<PortSpec>& ports, const char* what, std::vector<std::string>& problems) {
  std::set<std::string> seen;
  for (const PortSpec& p : ports) {
    if (!isIdentifier(p.name)) problems.push_back(std::string(what) + " port name '" + p.name + "' is not an identifier");
    if (!seen.insert(p.name).second) problems.push_back(std::string(what) + " port '" + p.name + "' declared twice");
    if (p.type_param.empty()) continue;
    const ParamSpec* t = c.findParam(p.type_param);
    if (!t || t->type != ParamType::String || t->choices.empty() || !t->default_value)
      problems.push_back(std::string(what) + " '" + p.name + "': typed by '" + p.type_param +
                         "', which must be a String parameter with a default and the types as its choices");
    else if (std::any_of(t->choices.begin(), t->choices.end(), isTruthType) && !c.isEvaluation())
      problems.push_back(std::string(what) + " '" + p.name + "' may carry ground truth: declare the stage .evaluation()");
  }
}

}  // namespace

std::vector<std::string> checkContract(const StageContract& c) {
  std::vector<std::string> problems;
  if (!isDottedName(c.type())) problems.push_back("stage type '" + c.type() + "' is not a dotted name like 'family.stage'");
  checkPorts(c, c.inputs(), "input", problems);
  if (c.inputs().size() > 32) problems.push_back("more than 32 inputs");
  for (const PortSpec& p : c.inputs())
    if (isTruthType(p.type) && !c.isEvaluation())
      problems.push_back("input '" + p.name + "' takes ground truth ('" + p.type + "'): declare the stage .evaluation()");
  checkPorts(c, c.outputs(), "output", problems);
  checkParams(c.params(), problems);
  checkOrders(c, problems);
  for (const RepeatedPortSpec& r : c.repeatedInputs()) {
    const ParamSpec* n = c.findParam(r.count_param);
    if (!n || n->type != ParamType::Int || !n->min || *n->min < 0 || !n->max || *n->max > 32)
      problems.push_back("repeated input '" + r.prefix + "': its count '" + r.count_param +
                         "' must be an Int parameter with a range within [0, 32]");
  }
  for (const PortSpec& o : c.outputs()) {
    if (!o.names_param.empty()) {
      const ParamSpec* p = c.findParam(o.names_param);
      if (!p || p->type != ParamType::String) problems.push_back("output '" + o.name + "': names its point by '" + o.names_param + "', not a String parameter");
    }
    for (const std::string& in : o.names_from)
      if (in != "*" && !c.findInput(in)) problems.push_back("output '" + o.name + "': takes its names from '" + in + "', not an input");
  }
  for (const ParamSpec& p : c.params())
    if (!p.feature_on.empty() && (p.type != ParamType::String || !c.findInput(p.feature_on)))
      problems.push_back("parameter '" + p.name + "': a feature on '" + p.feature_on + "' must be a String parameter naming an input");
  return problems;
}

std::vector<std::string> checkContract(const ResourceContract& c) {
  std::vector<std::string> problems;
  if (c.type().empty() || c.type().find_first_of(" \t:") != std::string::npos)
    problems.push_back("resource type '" + c.type() + "' is not a valid name");
  checkParams(c.params(), problems);
  checkOrders(c, problems);
  return problems;
}

// ---- Frame ---------------------------------------------------------------------------------

namespace {
std::vector<std::string> portNames(const std::vector<PortSpec>& ports) {
  std::vector<std::string> names;
  for (auto& p : ports) names.push_back(p.name);
  return names;
}
}  // namespace

std::size_t Frame::inputIndex(std::string_view port) const {
  const auto& ins = contract_.inputs();
  for (std::size_t i = 0; i < ins.size(); ++i)
    if (ins[i].name == port) return i;
  throw std::logic_error("no input port '" + std::string(port) + "' (inputs: " + text::join(portNames(ins)) + ")");
}

std::size_t Frame::outputIndex(std::string_view port) const {
  const auto& outs = contract_.outputs();
  for (std::size_t i = 0; i < outs.size(); ++i)
    if (outs[i].name == port) return i;
  throw std::logic_error("no output port '" + std::string(port) + "' (outputs: " + text::join(portNames(outs)) + ")");
}

void Frame::checkType(std::size_t output, std::string_view type) const {
  const PortSpec& p = contract_.outputs()[output];
  if (p.type != type)
    throw PacketTypeError("output '" + p.name + "' is declared '" + p.type + "', emitted '" + std::string(type) + "'");
}

void Frame::missingInput(std::string_view port) const {
  throw std::logic_error("input '" + std::string(port) + "' is absent this frame (declare it required, or read it with tryIn)");
}

}  // namespace rhecs
