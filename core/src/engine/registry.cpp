#include "rhecs/engine/registry.hpp"

#include <dlfcn.h>

namespace rhecs {

Registry::Registry() = default;

Registry::~Registry() {
  // Types (their factories and contracts) hold code from the plugins: drop them first.
  stages_.clear();
  resources_.clear();
  // Plugins stay mapped until the process exits: objects they created (resources held by a
  // caller, static packets' type names) may outlive the registry, and dlclose of C++ code
  // with static destructors is fragile. The handles are intentionally not closed.
}

std::size_t PluginLoadReport::problemCount() const {
  std::size_t n = 0;
  for (const auto& f : files) n += f.problems.size();
  return n;
}

void Registry::refuse(std::string message) {
  if (loading_) loading_->problems.push_back(std::move(message));
  else throw std::logic_error(message);
}

namespace {
/// Registers one type in `own`, refusing a contract that contradicts itself and a name taken
/// in either map. Returns the refusal, or "" when registered.
template <class Type, class Contract, class Create, class Other>
std::string addType(std::map<std::string, Type, std::less<>>& own, const Other& other, const char* kind, Contract contract,
                    Create create, const std::string& origin) {
  const std::string type = contract.type();
  for (auto& p : checkContract(contract)) return std::string(kind) + " '" + type + "' refused: " + p;
  if (auto it = own.find(type); it != own.end())
    return "duplicate " + std::string(kind) + " type '" + type + "': already registered by " + it->second.origin + "; refused";
  if (other.count(type)) return std::string(kind) + " type '" + type + "' is already the name of another kind of type; refused";
  own.emplace(type, Type{std::move(contract), std::move(create), origin});
  return "";
}
}  // namespace

void Registry::addStage(StageContract contract, std::function<std::unique_ptr<Stage>(const Config&)> create) {
  const std::string type = contract.type();
  std::string refusal = addType(stages_, resources_, "stage", std::move(contract), std::move(create),
                                loading_ ? loading_->path : "(built in)");
  if (!refusal.empty()) return refuse(std::move(refusal));
  if (loading_) loading_->types.push_back("stage " + type);
}

void Registry::addResource(ResourceContract contract, std::function<std::shared_ptr<Resource>(const Config&)> create) {
  const std::string type = contract.type();
  std::string refusal = addType(resources_, stages_, "resource", std::move(contract), std::move(create),
                                loading_ ? loading_->path : "(built in)");
  if (!refusal.empty()) return refuse(std::move(refusal));
  if (loading_) loading_->types.push_back("resource " + type);
}

const StageType* Registry::findStage(std::string_view type) const {
  auto it = stages_.find(type);
  return it == stages_.end() ? nullptr : &it->second;
}

const ResourceType* Registry::findResource(std::string_view type) const {
  auto it = resources_.find(type);
  return it == resources_.end() ? nullptr : &it->second;
}

std::vector<std::string> Registry::stageTypes() const {
  std::vector<std::string> out;
  for (auto& [k, v] : stages_) out.push_back(k);
  return out;
}

std::vector<std::string> Registry::resourceTypes() const {
  std::vector<std::string> out;
  for (auto& [k, v] : resources_) out.push_back(k);
  return out;
}

}  // namespace rhecs
