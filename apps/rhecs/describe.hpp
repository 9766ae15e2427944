#pragma once
#include <string>

#include "rhecs/engine/registry.hpp"

namespace rhecs::app {
std::string describeStage(const StageType& type);
std::string describeResource(const ResourceType& type);
std::string describeLoadReport(const PluginLoadReport& report, bool verbose);
}  // namespace rhecs::app
