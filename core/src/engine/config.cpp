#include "rhecs/engine/config.hpp"

namespace rhecs {

Config::Config(std::string name, std::string type, std::map<std::string, ParamValue, std::less<>> params,
               std::map<std::string, std::shared_ptr<Resource>, std::less<>> resources, RunInfo run, Logger log)
    : name_(std::move(name)), type_(std::move(type)), params_(std::move(params)),
      resources_(std::move(resources)), run_(run), log_(std::move(log)) {}

const ParamValue& Config::raw(std::string_view name) const {
  auto it = params_.find(name);
  if (it == params_.end()) throw ConfigError(where() + ": no parameter '" + std::string(name) + "' in its contract");
  return it->second;
}

void Config::typeMismatch(std::string_view name, const char* wanted) const {
  throw ConfigError(where() + ": parameter '" + std::string(name) + "' read as " + wanted +
                    ", but declared as another type");
}

}  // namespace rhecs
