#pragma once
// Contracts: what a stage or resource type declares about itself, in one place, readable
// without instantiating it (MediaPipe's GetContract, gst-inspect's pad templates and
// properties). The validator, `rhecs describe` and the engine all read the same contract.
#include <initializer_list>
#include <map>
#include <string>
#include <type_traits>
#include <vector>

#include "rhecs/engine/packet.hpp"
#include "rhecs/engine/params.hpp"

namespace rhecs {

struct PortSpec {
  std::string name;
  std::string type;  ///< PacketTraits<T>::name
  std::string doc;
  bool optional = false;  ///< inputs only: the stage also runs when it is absent
  /// Outputs of named points (features, world points): which names the packet carries, so that
  /// validation can check that names agree along the graph. `names_param`: the one name is this
  /// String parameter's value; `names_from`: the union of what these inputs carry ("*": all).
  std::string names_param;
  std::vector<std::string> names_from;
  /// Not empty: the port's type is this String parameter's value (a transport stage carries any
  /// type); `type` is filled in by StageContract::resolved().
  std::string type_param;
};

/// Inputs whose number is a parameter's value (vision.merge's `inputs: 3` gives in0, in1, in2),
/// all required; resolved by StageContract::resolved() when the pipeline is validated.
struct RepeatedPortSpec {
  std::string prefix;
  std::string type;
  std::string doc;
  std::string count_param;  ///< an Int parameter
};

/// Whether a device stage touches the physical world. A pipeline with a stage that senses it and
/// one that acts on it closes a loop through the world (the hand moves, the camera sees it): its
/// frames must run one at a time, as with a feedback edge.
enum class WorldRole { None, Senses, Acts };

namespace detail {
template <class T>
constexpr ParamType paramTypeOf() {
  if constexpr (std::is_same_v<T, bool>) return ParamType::Bool;
  else if constexpr (std::is_integral_v<T>) return ParamType::Int;
  else if constexpr (std::is_floating_point_v<T>) return ParamType::Double;
  else if constexpr (std::is_same_v<T, std::vector<double>>) return ParamType::DoubleList;
  else return ParamType::String;
}
template <class T>
ParamValue toParamValue(const T& v) {
  if constexpr (std::is_same_v<T, bool>) return ParamValue(v);
  else if constexpr (std::is_integral_v<T>) return ParamValue(static_cast<std::int64_t>(v));
  else if constexpr (std::is_floating_point_v<T>) return ParamValue(static_cast<double>(v));
  else if constexpr (std::is_same_v<T, std::vector<double>>) return ParamValue(v);
  else return ParamValue(std::string(v));
}
}  // namespace detail

/// Parameter declarations shared by stage and resource contracts. Modifiers (range, unit,
/// choices) apply to the parameter declared last.
template <class Self>
class ParamDeclarations {
 public:
  /// An optional parameter; its type is the default's type.
  template <class T>
  Self& param(std::string name, const T& default_value, std::string doc) {
    ParamSpec p;
    p.name = std::move(name);
    p.type = detail::paramTypeOf<std::decay_t<T>>();
    p.default_value = detail::toParamValue(default_value);
    p.doc = std::move(doc);
    params_.push_back(std::move(p));
    return self();
  }
  /// A parameter the pipeline file must give.
  template <class T>
  Self& requiredParam(std::string name, std::string doc) {
    ParamSpec p;
    p.name = std::move(name);
    p.type = detail::paramTypeOf<T>();
    p.doc = std::move(doc);
    params_.push_back(std::move(p));
    return self();
  }
  /// A reference, by name, to a resource declared under `resources:` of the given type.
  Self& resource(std::string name, std::string resource_type, std::string doc) {
    ParamSpec p;
    p.name = std::move(name);
    p.type = ParamType::Resource;
    p.resource_type = std::move(resource_type);
    p.doc = std::move(doc);
    params_.push_back(std::move(p));
    return self();
  }
  Self& range(double min, double max) { last().min = min; last().max = max; return self(); }
  Self& min(double value) { last().min = value; return self(); }
  Self& max(double value) { last().max = value; return self(); }
  Self& unit(std::string unit) { last().unit = std::move(unit); return self(); }
  Self& size(std::size_t n) { last().list_size = n; return self(); }
  /// A list of exactly n numbers, or an empty one (the default meaning "not given").
  Self& sizeOrEmpty(std::size_t n) { last().list_size = n; last().list_may_be_empty = true; return self(); }
  Self& choices(const std::vector<std::string>& values) {
    for (const std::string& v : values) last().choices.push_back(v);
    return self();
  }
  Self& choices(std::initializer_list<const char*> values) {
    for (const char* v : values) last().choices.emplace_back(v);
    return self();
  }
  /// The (String) parameter names a feature that must reach `input`: validation says so when the
  /// names the input carries are known and this one is not among them.
  Self& featureOn(std::string input) { last().feature_on = std::move(input); return self(); }
  /// A rule: parameter `lesser` ≤ parameter `greater` (both numeric), checked by validation.
  Self& lessOrEqual(std::string lesser, std::string greater) {
    orders_.push_back({std::move(lesser), std::move(greater)});
    return self();
  }

  const std::vector<ParamSpec>& params() const { return params_; }
  const std::vector<ParamOrder>& orders() const { return orders_; }
  const ParamSpec* findParam(std::string_view name) const;

 protected:
  std::vector<ParamSpec> params_;
  std::vector<ParamOrder> orders_;

 private:
  Self& self() { return static_cast<Self&>(*this); }
  ParamSpec& last();
};

template <class Self>
const ParamSpec* ParamDeclarations<Self>::findParam(std::string_view name) const {
  for (const ParamSpec& p : params_)
    if (p.name == name) return &p;
  return nullptr;
}
template <class Self>
ParamSpec& ParamDeclarations<Self>::last() {
  if (params_.empty()) throw std::logic_error("contract: a parameter modifier needs a parameter before it");
  return params_.back();
}

class StageContract : public ParamDeclarations<StageContract> {
 public:
  StageContract(std::string type, std::string doc) : type_(std::move(type)), doc_(std::move(doc)) {}

  template <class T>
  StageContract& input(std::string name, std::string doc) {
    inputs_.push_back({std::move(name), std::string(PacketTraits<T>::name), std::move(doc), false, {}, {}, {}});
    return *this;
  }
  template <class T>
  StageContract& optionalInput(std::string name, std::string doc) {
    inputs_.push_back({std::move(name), std::string(PacketTraits<T>::name), std::move(doc), true, {}, {}, {}});
    return *this;
  }
  template <class T>
  StageContract& output(std::string name, std::string doc) {
    outputs_.push_back({std::move(name), std::string(PacketTraits<T>::name), std::move(doc), false, {}, {}, {}});
    return *this;
  }
  /// An input, or an output, whose packet type is the value of the String parameter `type_param`
  /// (declare it with the types it may take as its choices): a transport carries any type, and
  /// validation checks the edges against the type the pipeline names.
  StageContract& inputTypedBy(std::string name, std::string type_param, std::string doc) {
    inputs_.push_back({std::move(name), {}, std::move(doc), false, {}, {}, std::move(type_param)});
    return *this;
  }
  StageContract& outputTypedBy(std::string name, std::string type_param, std::string doc) {
    outputs_.push_back({std::move(name), {}, std::move(doc), false, {}, {}, std::move(type_param)});
    return *this;
  }
  /// Inputs `prefix`0 … `prefix`(N−1), N the value of the Int parameter `count_param`.
  template <class T>
  StageContract& repeatedInput(std::string prefix, std::string count_param, std::string doc) {
    repeated_.push_back({std::move(prefix), std::string(PacketTraits<T>::name), std::move(doc), std::move(count_param)});
    return *this;
  }
  /// The output declared last carries one point named by the String parameter `param`.
  StageContract& namedBy(std::string param);
  /// The output declared last carries the names its inputs carry (none named: all inputs).
  StageContract& namesFrom(std::initializer_list<const char*> inputs = {});
  /// No name may reach the stage on two inputs (a merge): checked by validation.
  StageContract& distinctNames() { distinct_names_ = true; return *this; }
  StageContract& sensesWorld() { world_ = WorldRole::Senses; return *this; }
  StageContract& actsOnWorld() { world_ = WorldRole::Acts; return *this; }
  /// The stage keeps no state between frames: the engine may run several frames through it
  /// at once. Stages are stateful (serial, in frame order) unless they say this.
  StageContract& stateless() { stateless_ = true; return *this; }
  /// The stage evaluates or records: it may read ground-truth ports (packet types named
  /// "truth.*"), which every other stage is refused, so that no controller can cheat.
  StageContract& evaluation() { evaluation_ = true; return *this; }

  const std::string& type() const { return type_; }
  const std::string& doc() const { return doc_; }
  const std::vector<PortSpec>& inputs() const { return inputs_; }
  const std::vector<PortSpec>& outputs() const { return outputs_; }
  bool isStateless() const { return stateless_; }
  bool isEvaluation() const { return evaluation_; }
  bool hasDistinctNames() const { return distinct_names_; }
  WorldRole world() const { return world_; }
  const std::vector<RepeatedPortSpec>& repeatedInputs() const { return repeated_; }
  /// This contract for a stage with these parameters: its repeated inputs made concrete (added to
  /// inputs(); none when the count is missing), its ports typed by a parameter given that type.
  StageContract resolved(const std::map<std::string, ParamValue, std::less<>>& params) const;
  /// A stage without inputs is a source: it starts every frame.
  bool isSource() const { return inputs_.empty() && repeated_.empty(); }
  const PortSpec* findInput(std::string_view name) const;
  const PortSpec* findOutput(std::string_view name) const;

 private:
  std::string type_, doc_;
  std::vector<PortSpec> inputs_, outputs_;
  std::vector<RepeatedPortSpec> repeated_;
  bool stateless_ = false;
  bool evaluation_ = false;
  bool distinct_names_ = false;
  WorldRole world_ = WorldRole::None;
};

/// Packet types on the ground-truth side channel.
inline bool isTruthType(std::string_view type) { return type.substr(0, 6) == "truth."; }

class ResourceContract : public ParamDeclarations<ResourceContract> {
 public:
  ResourceContract(std::string type, std::string doc) : type_(std::move(type)), doc_(std::move(doc)) {}
  /// The resource also serves where an interface of this name is asked for (its C++ class
  /// implements it): a Resource parameter of type `name` accepts it.
  ResourceContract& provides(std::string name) {
    provides_.push_back(std::move(name));
    return *this;
  }
  const std::string& type() const { return type_; }
  const std::string& doc() const { return doc_; }
  const std::vector<std::string>& provided() const { return provides_; }
  bool serves(std::string_view wanted) const {
    if (type_ == wanted) return true;
    for (const auto& p : provides_)
      if (p == wanted) return true;
    return false;
  }

 private:
  std::string type_, doc_;
  std::vector<std::string> provides_;
};

/// Problems in a contract itself (a default outside its own range, duplicate port names...),
/// found when a plugin registers it. Empty when the contract is sound.
std::vector<std::string> checkContract(const StageContract& contract);
std::vector<std::string> checkContract(const ResourceContract& contract);

}  // namespace rhecs
