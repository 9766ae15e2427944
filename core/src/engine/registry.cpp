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

void Registry::addStage(StageContract contract, std::function<std::unique_ptr<Stage>(const Config&)> create) {
  std::string type = contract.type();
  for (auto& p : checkContract(contract)) return refuse("stage '" + type + "' refused: " + p);
  if (auto it = stages_.find(type); it != stages_.end())
    return refuse("duplicate stage type '" + type + "': already registered by " + it->second.origin + "; refused");
  if (resources_.count(type))
    return refuse("stage type '" + type + "' has the name of a resource type; refused");
  std::string origin = loading_ ? loading_->path : "(built in)";
  stages_.emplace(type, StageType{std::move(contract), std::move(create), origin});
  if (loading_) loading_->types.push_back("stage " + type);
}

void Registry::addResource(ResourceContract contract, std::function<std::shared_ptr<Resource>(const Config&)> create) {
  std::string type = contract.type();
  for (auto& p : checkContract(contract)) return refuse("resource '" + type + "' refused: " + p);
  if (auto it = resources_.find(type); it != resources_.end())
    return refuse("duplicate resource type '" + type + "': already registered by " + it->second.origin + "; refused");
  if (stages_.count(type))
    return refuse("resource type '" + type + "' has the name of a stage type; refused");
  std::string origin = loading_ ? loading_->path : "(built in)";
  resources_.emplace(type, ResourceType{std::move(contract), std::move(create), origin});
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
