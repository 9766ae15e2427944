#pragma once
// Parameter values and their declared specifications.
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace rhecs {

enum class ParamType { Bool, Int, Double, String, DoubleList, Resource };

/// A validated parameter value. Int params hold int64_t, Double params double (an integer
/// literal given for a Double param is converted), Resource params the resource's name.
using ParamValue = std::variant<bool, std::int64_t, double, std::string, std::vector<double>>;

std::string toString(ParamType type);
std::string formatValue(const ParamValue& value);
/// The number an Int or Double value holds (0 for other kinds).
double numericValue(const ParamValue& value);

struct ParamSpec {
  std::string name;
  ParamType type = ParamType::Double;
  std::optional<ParamValue> default_value;  ///< empty: the parameter is required
  std::optional<double> min;                ///< inclusive, for Int, Double, DoubleList elements
  std::optional<double> max;
  std::vector<std::string> choices;         ///< allowed values of a String param (empty: any)
  std::string unit;                         ///< e.g. "m", "rad", "px", "Hz"
  std::string doc;
  std::string resource_type;                ///< for Resource params: the required resource type
  std::optional<std::size_t> list_size;     ///< for DoubleList: required length
  bool list_may_be_empty = false;           ///< for DoubleList: ... or no numbers at all ("not given")
  std::string feature_on;                   ///< String naming a feature: it must reach this input (validated)

  bool required() const { return !default_value.has_value(); }
};

/// A rule between two numeric parameters that the contract states and `validate` checks:
/// `lesser` ≤ `greater` (intensity_min ≤ intensity_max).
struct ParamOrder {
  std::string lesser, greater;
};

}  // namespace rhecs
