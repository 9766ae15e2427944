#pragma once
// The one YAML document of a configuration text (a pipeline, a batch file), and what follows it.
// yaml-cpp 0.7's LoadAll never returns on a token no document can begin with (a ',' outside
// [ ] and { }: yaml-cpp issue 1040): it parses an empty document there again and again, without
// moving past it, until memory runs out. This reads the first document and looks past it
// without that loop. For code that links yaml-cpp itself (core, the tool).
#include <yaml-cpp/yaml.h>

#include <string>

namespace rhecs {

struct YamlDocument {
  YAML::Node root;  ///< the first document; Null when the text holds none (empty, only comments)
  enum class After {
    Nothing,
    Document,  ///< a second document: `where` is its first node (after the '---')
    Stray,     ///< at `where` is what no YAML node can begin with (a ',' outside [ ] and { })
  } after = After::Nothing;
  YAML::Mark where;  ///< where that begins (After::Nothing: unset)
};

/// Throws YAML::Exception, with its place, where the first document is not valid YAML.
YamlDocument loadYamlDocument(const std::string& text);

}  // namespace rhecs
