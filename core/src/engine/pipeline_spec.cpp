#include "pipeline_spec.hpp"

#include <map>
#include <set>

#include "rhecs/yaml_document.hpp"
#include "text.hpp"

namespace rhecs::spec {

SourceLoc locOf(const YAML::Mark& m, const std::string& file) {
  if (m.line < 0) return {file, 0, 0};
  return {file, m.line + 1, m.column + 1};
}
SourceLoc locOf(const YAML::Node& node, const std::string& file) { return locOf(node.Mark(), file); }

namespace {

const char* kindOf(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Map: return "a map";
    case YAML::NodeType::Sequence: return "a list";
    case YAML::NodeType::Scalar: return "a scalar";
    case YAML::NodeType::Null: return "nothing";
    default: return "an undefined value";
  }
}

bool isIdentifier(const std::string& s) {
  if (s.empty() || std::isdigit(static_cast<unsigned char>(s[0]))) return false;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) return false;
  return true;
}

struct Parser {
  std::string file;
  std::vector<Diagnostic>& errors;

  SourceLoc loc(const YAML::Node& n) const { return locOf(n, file); }
  void error(const SourceLoc& l, std::string msg) { errors.push_back({l, std::move(msg)}); }

  /// Iterates a map's entries, reporting non-scalar and duplicate keys.
  template <class Fn>
  void forEachKey(const YAML::Node& map, const std::string& what, Fn&& fn) {
    std::map<std::string, int> first_line;
    for (auto it = map.begin(); it != map.end(); ++it) {
      const YAML::Node key = it->first;  // a copy: it-> yields a temporary proxy
      if (!key.IsScalar()) {
        error(loc(key), what + ": keys must be plain names, got " + kindOf(key));
        continue;
      }
      std::string k = key.Scalar();
      auto [pos, inserted] = first_line.emplace(k, loc(key).line);
      if (!inserted) {
        error(loc(key), "duplicate key '" + k + "' in " + what + " (first at line " + std::to_string(pos->second) + ")");
        continue;
      }
      const YAML::Node value = it->second;
      fn(k, key, value);
    }
  }

  void entries(const YAML::Node& map, const std::string& what, std::vector<Entry>& out) {
    if (map.IsNull()) return;
    if (!map.IsMap()) {
      error(loc(map), what + " must be a map of 'name: value', got " + kindOf(map));
      return;
    }
    forEachKey(map, what, [&](const std::string& k, const YAML::Node& key, const YAML::Node& value) {
      out.push_back({k, loc(key), {value, loc(value)}});
    });
  }

  void nodes(const YAML::Node& map, const char* section, bool is_stage, std::vector<Node>& out,
             std::map<std::string, SourceLoc>& names) {
    if (map.IsNull()) return;
    if (!map.IsMap()) {
      error(loc(map), std::string(section) + ": must be a map of 'name: { type: ..., ... }', got " + kindOf(map));
      return;
    }
    for (auto it = map.begin(); it != map.end(); ++it) {
      const YAML::Node key = it->first;  // a copy: it-> yields a temporary proxy
      const YAML::Node body = it->second;
      if (!key.IsScalar()) {
        error(loc(key), std::string(section) + ": names must be plain identifiers");
        continue;
      }
      Node n;
      n.name = key.Scalar();
      n.loc = loc(key);
      if (!isIdentifier(n.name))
        error(n.loc, "name '" + n.name + "' is not an identifier (letters, digits, _; not starting with a digit)");
      if (auto [pos, inserted] = names.emplace(n.name, n.loc); !inserted) {
        error(n.loc, "duplicate name '" + n.name + "' (first at line " + std::to_string(pos->second.line) +
                         "); stage and resource names must be unique");
        continue;
      }
      if (!body.IsMap()) {
        error(loc(body), std::string(is_stage ? "stage" : "resource") + " '" + n.name +
                             "' must be a map with 'type:'" + (is_stage ? ", 'in:' and 'params:'" : " and 'params:'") +
                             ", got " + kindOf(body));
        continue;
      }
      const std::vector<std::string> keys = is_stage ? std::vector<std::string>{"type", "in", "params"}
                                                     : std::vector<std::string>{"type", "params"};
      forEachKey(body, std::string(is_stage ? "stage '" : "resource '") + n.name + "'",
                 [&](const std::string& k, const YAML::Node& knode, const YAML::Node& v) {
                   if (k == "type") {
                     if (!v.IsScalar()) {
                       error(loc(v), "'type' must be a type name, got " + std::string(kindOf(v)));
                       return;
                     }
                     n.type = v.Scalar();
                     n.type_loc = loc(v);
                     n.has_type = true;
                   } else if (k == "params") {
                     entries(v, "params of '" + n.name + "'", n.params);
                   } else if (k == "in" && is_stage) {
                     entries(v, "inputs of '" + n.name + "'", n.inputs);
                   } else {
                     error(loc(knode), "unknown key '" + k + "' in " + (is_stage ? "stage '" : "resource '") + n.name +
                                           "'; valid keys: " + text::join(keys) + text::didYouMean(k, keys));
                   }
                 });
      if (!n.has_type) error(n.loc, std::string(is_stage ? "stage '" : "resource '") + n.name + "' has no 'type:'");
      out.push_back(std::move(n));
    }
  }
};

}  // namespace

Spec parse(const std::string& yaml_text, const std::string& file, std::vector<Diagnostic>& errors) {
  Spec spec;
  spec.file = file;
  spec.root_loc = {file, 1, 1};
  YAML::Node root;
  try {
    const YamlDocument doc = loadYamlDocument(yaml_text);
    if (doc.after != YamlDocument::After::Nothing) {
      errors.push_back({locOf(doc.where, file), doc.after == YamlDocument::After::Document
                                                    ? "a pipeline file holds one YAML document; a second one begins here (after '---')"
                                                    : "malformed YAML: no value can begin here (a ',' outside [ ] and { }?)"});
      return spec;
    }
    root = doc.root;
  } catch (const YAML::Exception& e) {
    SourceLoc l{file, e.mark.line >= 0 ? e.mark.line + 1 : 0, e.mark.column >= 0 ? e.mark.column + 1 : 0};
    errors.push_back({l, "malformed YAML: " + e.msg});
    return spec;
  }
  Parser p{file, errors};
  if (!root.IsMap()) {
    errors.push_back({spec.root_loc, std::string("a pipeline file must be a map with 'stages:' (and optionally "
                                                 "'name:', 'resources:', 'run:'), got ") + kindOf(root)});
    return spec;
  }
  std::map<std::string, SourceLoc> names;
  const std::vector<std::string> top = {"name", "description", "resources", "stages", "run"};
  // resources first, whatever their place in the file, so that stage names clash with them.
  if (root["resources"]) p.nodes(root["resources"], "resources", false, spec.resources, names);
  p.forEachKey(root, "the pipeline", [&](const std::string& k, const YAML::Node& key, const YAML::Node& v) {
    if (k == "name") {
      if (!v.IsScalar()) p.error(p.loc(v), "'name' must be a string");
      else spec.name = v.Scalar(), spec.name_loc = p.loc(v);
    } else if (k == "description" || k == "resources") {
    } else if (k == "stages") {
      spec.has_stages = true;
      p.nodes(v, "stages", true, spec.stages, names);
    } else if (k == "run") {
      p.entries(v, "run", spec.run);
    } else {
      p.error(p.loc(key), "unknown top-level key '" + k + "'; valid keys: " + text::join(top) + text::didYouMean(k, top));
    }
  });
  if (!spec.has_stages) errors.push_back({spec.root_loc, "the pipeline has no 'stages:'"});
  return spec;
}

namespace {

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  for (;;) {
    std::size_t end = s.find(sep, start);
    parts.push_back(s.substr(start, end == std::string::npos ? std::string::npos : end - start));
    if (end == std::string::npos) return parts;
    start = end + 1;
  }
}

void setEntry(std::vector<Entry>& entries, const std::string& key, const Value& v, const SourceLoc& l) {
  // Built anew by copy-construction: assigning a YAML::Node (as erase or `e.value = v` would)
  // writes into the node it refers to, so a removed parameter's neighbour took another's value.
  std::vector<Entry> next;
  bool found = false;
  for (const Entry& e : entries) {
    if (e.key != key) next.push_back(e);
    else if (!found && !v.node.IsNull()) next.push_back(Entry{key, l, v}), found = true;
  }
  // "KEY=" with nothing removes it (an input disconnected, a parameter back to its default).
  if (!found && !v.node.IsNull()) next.push_back(Entry{key, l, v});
  entries.swap(next);
}

}  // namespace

void applyOverrides(Spec& spec, const std::vector<std::string>& overrides, std::vector<Diagnostic>& errors) {
  const char* forms = "valid paths: name, run.KEY, stages.NAME.type, stages.NAME.params.KEY, "
                      "stages.NAME.in.PORT, resources.NAME.type, resources.NAME.params.KEY";
  for (const std::string& o : overrides) {
    SourceLoc l{"--set " + o, 0, 0};
    auto eq = o.find('=');
    if (eq == std::string::npos || eq == 0) {
      errors.push_back({l, "expected path=value"});
      continue;
    }
    std::string path = o.substr(0, eq), text_value = o.substr(eq + 1);
    Value v;
    v.loc = l;
    try {
      v.node = YAML::Load(text_value);
    } catch (const YAML::Exception& e) {
      errors.push_back({l, "value is not valid YAML: " + e.msg});
      continue;
    }
    auto parts = split(path, '.');
    if (parts.size() == 1 && parts[0] == "name") {
      if (!v.node.IsScalar()) errors.push_back({l, "'name' must be a string"});
      else spec.name = v.node.Scalar(), spec.name_loc = l;
      continue;
    }
    if (parts.size() == 2 && parts[0] == "run") {
      setEntry(spec.run, parts[1], v, l);
      continue;
    }
    if (parts.size() >= 3 && (parts[0] == "stages" || parts[0] == "resources")) {
      bool is_stage = parts[0] == "stages";
      auto& list = is_stage ? spec.stages : spec.resources;
      Node* target = nullptr;
      std::vector<std::string> names;
      for (Node& n : list) {
        names.push_back(n.name);
        if (n.name == parts[1]) target = &n;
      }
      if (!target) {
        errors.push_back({l, std::string("no ") + (is_stage ? "stage" : "resource") + " named '" + parts[1] +
                                 "' in the pipeline; " + (is_stage ? "stages: " : "resources: ") + text::join(names) +
                                 text::didYouMean(parts[1], names)});
        continue;
      }
      if (parts.size() == 3 && parts[2] == "type") {
        if (!v.node.IsScalar()) {
          errors.push_back({l, "'type' must be a type name"});
          continue;
        }
        target->type = v.node.Scalar();
        target->type_loc = l;
        target->has_type = true;
        continue;
      }
      if (parts.size() == 4 && parts[2] == "params") {
        setEntry(target->params, parts[3], v, l);
        continue;
      }
      if (parts.size() == 4 && parts[2] == "in" && is_stage) {
        setEntry(target->inputs, parts[3], v, l);
        continue;
      }
    }
    errors.push_back({l, "cannot override '" + path + "'; " + forms});
  }
}

}  // namespace rhecs::spec
