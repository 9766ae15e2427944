#pragma once
// Config: what a stage or resource receives at construction: its validated parameters (every
// declared parameter present, defaults filled in) and the resources it refers to.
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>

#include "rhecs/engine/log.hpp"
#include "rhecs/engine/params.hpp"
#include "rhecs/engine/resource.hpp"

namespace rhecs {

/// Facts about the run every stage may need.
struct RunInfo {
  double rate_hz = 60.0;   ///< frame rate of the source (run.rate_hz)
  bool realtime = false;   ///< clock: realtime (true) or simulated
  /// clock: source: the source paces the run (a camera blocks until it has a frame); a source
  /// that reads a file should deliver it at the pace of its time stamps, as the camera did.
  bool source_paced = false;
};

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Config {
 public:
  Config(std::string name, std::string type, std::map<std::string, ParamValue, std::less<>> params,
         std::map<std::string, std::shared_ptr<Resource>, std::less<>> resources, RunInfo run, Logger log = {});

  const std::string& name() const { return name_; }
  const std::string& type() const { return type_; }
  const RunInfo& run() const { return run_; }
  /// The stage's (or resource's) logger: keep a copy for messages outside process() (close).
  const Logger& log() const { return log_; }

  /// The value of a declared parameter: T is bool, an integer type, double, std::string or
  /// std::vector<double>, matching the declared type.
  template <class T>
  T param(std::string_view name) const;

  /// The resource named by a Resource parameter, as its concrete type.
  template <class T>
  std::shared_ptr<T> resource(std::string_view param_name) const {
    auto it = resources_.find(param_name);
    if (it == resources_.end())
      throw ConfigError(where() + ": no resource parameter '" + std::string(param_name) + "'");
    // dynamic_pointer_cast also cross-casts to an interface the resource provides.
    auto typed = std::dynamic_pointer_cast<T>(it->second);
    if (!typed)
      throw ConfigError(where() + ": resource parameter '" + std::string(param_name) +
                        "' refers to a resource of another C++ type");
    return typed;
  }

  const std::map<std::string, ParamValue, std::less<>>& params() const { return params_; }

 private:
  const ParamValue& raw(std::string_view name) const;
  [[noreturn]] void typeMismatch(std::string_view name, const char* wanted) const;
  std::string where() const { return "'" + name_ + "' (" + type_ + ")"; }

  std::string name_, type_;
  std::map<std::string, ParamValue, std::less<>> params_;
  std::map<std::string, std::shared_ptr<Resource>, std::less<>> resources_;
  RunInfo run_;
  Logger log_;
};

template <class T>
T Config::param(std::string_view name) const {
  const ParamValue& v = raw(name);
  if constexpr (std::is_same_v<T, bool>) {
    if (auto* b = std::get_if<bool>(&v)) return *b;
    typeMismatch(name, "bool");
  } else if constexpr (std::is_integral_v<T>) {
    if (auto* i = std::get_if<std::int64_t>(&v)) return static_cast<T>(*i);
    typeMismatch(name, "int");
  } else if constexpr (std::is_floating_point_v<T>) {
    if (auto* d = std::get_if<double>(&v)) return static_cast<T>(*d);
    typeMismatch(name, "double");
  } else if constexpr (std::is_same_v<T, std::vector<double>>) {
    if (auto* l = std::get_if<std::vector<double>>(&v)) return *l;
    typeMismatch(name, "double list");
  } else {
    if (auto* s = std::get_if<std::string>(&v)) return T(*s);
    typeMismatch(name, "string");
  }
}

}  // namespace rhecs
