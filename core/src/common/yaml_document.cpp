#include "rhecs/yaml_document.hpp"

#include <yaml-cpp/eventhandler.h>

#include <optional>
#include <sstream>
#include <vector>

namespace rhecs {

namespace {

bool samePlace(const YAML::Mark& a, const YAML::Mark& b) { return a.pos == b.pos && a.line == b.line && a.column == b.column; }

/// Stops the parse (thrown from the handler) once what follows the first document is known.
struct Stop {};

/// Records where documents begin, and where the second one's first node is; stops at the third
/// document, or at one that begins where the one before began: that one read nothing, and every
/// one after it would be the same.
class DocumentStarts : public YAML::EventHandler {
 public:
  std::vector<YAML::Mark> starts;
  std::optional<YAML::Mark> stuck, second_node;

  void OnDocumentStart(const YAML::Mark& mark) override {
    if (!starts.empty() && samePlace(mark, starts.back())) {
      stuck = mark;
      throw Stop{};
    }
    starts.push_back(mark);
    if (starts.size() == 3) throw Stop{};
  }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark& mark, YAML::anchor_t) override { node(mark); }
  void OnAlias(const YAML::Mark& mark, YAML::anchor_t) override { node(mark); }
  void OnScalar(const YAML::Mark& mark, const std::string&, YAML::anchor_t, const std::string&) override { node(mark); }
  void OnSequenceStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override { node(mark); }
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override { node(mark); }
  void OnMapEnd() override {}

 private:
  void node(const YAML::Mark& mark) {
    if (starts.size() == 2 && !second_node) second_node = mark;
  }
};

}  // namespace

YamlDocument loadYamlDocument(const std::string& text) {
  YamlDocument out;
  out.root = YAML::Load(text);  // the first document only: Load parses no further
  // Past it, events only (no nodes): at most three documents, or up to the first that reads nothing.
  std::istringstream in(text);
  YAML::Parser parser(in);
  DocumentStarts h;
  try {
    while (parser.HandleNextDocument(h)) {
    }
  } catch (const Stop&) {
  } catch (const YAML::Exception&) {
    if (h.starts.size() < 2) throw;  // in the first document (which Load read): not expected
    // An error in a second document: that it is there is the error to report.
  }
  if (h.stuck) out.after = YamlDocument::After::Stray, out.where = *h.stuck;
  else if (h.starts.size() > 1) out.after = YamlDocument::After::Document, out.where = h.second_node.value_or(h.starts[1]);
  return out;
}

}  // namespace rhecs
