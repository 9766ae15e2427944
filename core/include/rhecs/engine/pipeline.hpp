#pragma once
// Pipeline: a YAML pipeline file, parsed, overridden (--set), and checked against the
// Registry. Loading never throws on bad input: it returns every problem it found, each with
// the place in the file (file:line:col) and what would be valid.
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "rhecs/engine/params.hpp"
#include "rhecs/engine/registry.hpp"

namespace rhecs {

struct SourceLoc {
  std::string file;  ///< the pipeline file, or "--set" for a command-line override
  int line = 0;      ///< 1-based; 0 when unknown
  int col = 0;
  std::string str() const;  ///< "file:line:col" (or "file")
};

struct Diagnostic {
  SourceLoc loc;
  std::string message;
  std::string str() const { return loc.str() + ": " + message; }
};

/// Simulated: frames as fast as the graph takes them, stamped frame/rate_hz (deterministic).
/// Realtime: a tick every 1/rate_hz of wall time. Source: as simulated, but the source paces the
/// run (a camera delivers when it has a frame) and frames are stamped with the wall time.
enum class ClockKind { Simulated, Realtime, Source };

struct RunOptions {
  std::uint64_t frames = 0;        ///< 0: until the source ends or Ctrl-C
  int max_in_flight = 1;
  SourceLoc max_in_flight_loc;     ///< where it was given (line 0: not given)
  ClockKind clock = ClockKind::Simulated;
  double rate_hz = 60.0;
  /// Realtime only: this long before each tick the engine's worker threads are woken and kept
  /// spinning until the frame's source has run, so that its stages start at once rather than
  /// after a sleeping thread's wake-up (tens of µs on a virtual machine). Costs that much CPU
  /// time a frame per worker; 0: off.
  double wake_ahead_us = 0;
  SourceLoc wake_ahead_loc;  ///< where it was given (line 0: not given)
};

/// One input port bound to an upstream stage's output: `in: { port: stage.output }`, or
/// `stage.output@prev` for that output of the previous frame (a feedback edge: empty on the
/// first frame, so the port must be optional; the graph then runs one frame at a time).
struct InputBinding {
  std::string port;
  std::size_t from_stage = 0;   ///< index into Pipeline::stages
  std::string from_port;
  std::size_t from_output = 0;  ///< index of from_port in that stage's outputs
  bool previous_frame = false;  ///< a feedback edge (@prev)
};

struct PipelineResource {
  std::string name;
  const ResourceType* type = nullptr;
  std::map<std::string, ParamValue, std::less<>> params;  ///< complete, defaults filled
  SourceLoc loc;
};

struct PipelineStage {
  std::string name;
  const StageType* type = nullptr;
  StageContract contract{"", ""};  ///< the type's, its parameter-dependent ports resolved
  std::map<std::string, ParamValue, std::less<>> params;
  std::vector<InputBinding> inputs;  ///< connected inputs only, in contract order
  SourceLoc loc;
};

struct Pipeline {
  std::string name;
  std::string file;
  std::vector<PipelineResource> resources;  ///< in creation order (a resource after those it names)
  std::vector<PipelineStage> stages;        ///< in topological order (feedback edges aside); stages[0] is the source
  RunOptions run;
  /// Why the frames must run one at a time (a feedback edge, a loop through the world); empty: they need not.
  std::string one_frame_at_a_time;
};

struct PipelineLoad {
  std::optional<Pipeline> pipeline;  ///< set when there were no errors
  std::vector<Diagnostic> errors;
  bool ok() const { return pipeline.has_value(); }
};

/// `overrides` are "path=value" strings (--set): path is `name`, `run.KEY`,
/// `stages.NAME.type`, `stages.NAME.params.KEY`, `stages.NAME.in.PORT`,
/// `resources.NAME.type` or `resources.NAME.params.KEY`; value is YAML.
PipelineLoad loadPipelineFile(const std::string& path, const Registry& registry,
                              const std::vector<std::string>& overrides = {});
PipelineLoad loadPipelineText(const std::string& yaml_text, const std::string& display_name,
                              const Registry& registry, const std::vector<std::string>& overrides = {});

/// Graphviz dot of a loaded pipeline: stages as nodes, edges labelled with port and type;
/// feedback edges dashed, the loop through the world dotted (from the stages that act on it to
/// those that sense it), resources as cylinders.
std::string toDot(const Pipeline& pipeline);

}  // namespace rhecs
