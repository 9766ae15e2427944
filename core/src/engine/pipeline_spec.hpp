#pragma once
// The pipeline file as written: YAML parsed into plain structs, every node remembering where
// it came from. Internal to core; validate.cpp turns it into a rhecs::Pipeline.
#include <yaml-cpp/yaml.h>

#include <string>
#include <vector>

#include "rhecs/engine/pipeline.hpp"

namespace rhecs::spec {

struct Value {
  YAML::Node node;
  SourceLoc loc;
};

struct Entry {  // `key: value` in params:, in: or run:
  std::string key;
  SourceLoc key_loc;
  Value value;
};

struct Node {  // a stage or a resource
  std::string name;
  SourceLoc loc;
  std::string type;
  SourceLoc type_loc;
  bool has_type = false;
  std::vector<Entry> params;
  std::vector<Entry> inputs;  // stages only
};

struct Spec {
  std::string file;
  std::string name;
  SourceLoc name_loc;
  std::vector<Node> resources;
  std::vector<Node> stages;
  bool has_stages = false;
  std::vector<Entry> run;
  SourceLoc root_loc;
};

/// Parses; structural problems (not a map, unknown top-level key, duplicate names...) go to
/// `errors` and parsing continues where it can.
Spec parse(const std::string& yaml_text, const std::string& file, std::vector<Diagnostic>& errors);

/// Applies "path=value" overrides in order.
void applyOverrides(Spec& spec, const std::vector<std::string>& overrides, std::vector<Diagnostic>& errors);

SourceLoc locOf(const YAML::Mark& mark, const std::string& file);
SourceLoc locOf(const YAML::Node& node, const std::string& file);

}  // namespace rhecs::spec
