// Every kind of pipeline validation error, asserting its place (line:col) and its message.
#include "helpers.hpp"

using rhecs::test::allErrors;
using rhecs::test::hasError;
using rhecs::test::loadText;

namespace {
// A valid base: line numbers below refer to these lines.
const char* kValid = R"(name: ok
stages:
  src:  { type: test.source }
  mid:  { type: test.delay, in: { in: src.value } }
  sink: { type: test.sink, in: { in: mid.out } }
run: { frames: 10 }
)";
}  // namespace

TEST(Validation, AValidPipelineLoadsInTopologicalOrder) {
  auto l = loadText(kValid);
  ASSERT_TRUE(l.ok()) << allErrors(l);
  const auto& p = *l.pipeline;
  EXPECT_EQ(p.name, "ok");
  ASSERT_EQ(p.stages.size(), 3u);
  EXPECT_EQ(p.stages[0].name, "src");
  EXPECT_EQ(p.stages[2].name, "sink");
  EXPECT_EQ(p.stages[2].inputs.at(0).from_stage, 1u);
  EXPECT_EQ(p.run.frames, 10u);
  EXPECT_EQ(p.stages[1].params.at("max_delay_us"), rhecs::ParamValue(0.0));  // default filled in
}

TEST(Validation, StagesOutOfOrderInTheFileAreSorted) {
  auto l = loadText(R"(stages:
  sink: { type: test.sink, in: { in: mid.out } }
  mid:  { type: test.delay, in: { in: src.value } }
  src:  { type: test.source }
)");
  ASSERT_TRUE(l.ok()) << allErrors(l);
  EXPECT_EQ(l.pipeline->stages[0].name, "src");
  EXPECT_EQ(l.pipeline->stages[1].name, "mid");
  EXPECT_EQ(l.pipeline->stages[2].name, "sink");
  EXPECT_EQ(l.pipeline->name, "t");  // from the file name
}

TEST(Validation, MalformedYaml) {
  auto l = loadText("stages:\n  src: { type: test.source\n  x: 1\n");
  ASSERT_FALSE(l.ok());
  ASSERT_EQ(l.errors.size(), 1u);
  EXPECT_NE(l.errors[0].message.find("malformed YAML"), std::string::npos);
  EXPECT_GT(l.errors[0].loc.line, 0);
}

TEST(Validation, RootMustBeAMap) {
  auto l = loadText("- a\n- b\n");
  EXPECT_TRUE(hasError(l, 1, 1, "must be a map with 'stages:'"));
}

TEST(Validation, UnknownTopLevelKeySuggests) {
  auto l = loadText(std::string(kValid) + "stagse: {}\n");
  EXPECT_TRUE(hasError(l, 7, 1, "unknown top-level key 'stagse'"));
  EXPECT_TRUE(hasError(l, 7, 1, "did you mean 'stages'"));
}

TEST(Validation, UnknownStageTypeListsClosestNames) {
  auto l = loadText(R"(stages:
  src: { type: test.sorce }
)");
  EXPECT_TRUE(hasError(l, 2, 16, "unknown stage type 'test.sorce'"));
  EXPECT_TRUE(hasError(l, 2, 16, "did you mean 'test.source'"));
}

TEST(Validation, AResourceTypeUnderStagesIsExplained) {
  auto l = loadText(R"(stages:
  dev: { type: test.device }
)");
  EXPECT_TRUE(hasError(l, 2, 16, "is a resource type: it belongs under resources:"));
}

TEST(Validation, UnknownStageKey) {
  auto l = loadText(R"(stages:
  src: { type: test.source, parms: {} }
)");
  EXPECT_TRUE(hasError(l, 2, 29, "unknown key 'parms'"));
  EXPECT_TRUE(hasError(l, 2, 29, "did you mean 'params'"));
}

TEST(Validation, MissingType) {
  auto l = loadText(R"(stages:
  src: { params: {} }
)");
  EXPECT_TRUE(hasError(l, 2, 3, "stage 'src' has no 'type:'"));
}

TEST(Validation, UnknownInputPort) {
  auto l = loadText(R"(stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { inn: src.value, in: src.value } }
)");
  EXPECT_TRUE(hasError(l, 3, 34, "has no input 'inn' (did you mean 'in'"));
  EXPECT_TRUE(hasError(l, 3, 34, "inputs: in, extra"));
}

TEST(Validation, UnknownOutputPortInAReference) {
  auto l = loadText(R"(stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { in: src.valeu } }
)");
  EXPECT_TRUE(hasError(l, 3, 38, "stage 'src' (test.source) has no output 'valeu' (did you mean 'value'"));
}

TEST(Validation, ReferenceMustBeStageDotPort) {
  auto l = loadText(R"(stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { in: src } }
)");
  EXPECT_TRUE(hasError(l, 3, 38, "must name an output as 'stage.port'"));
}

TEST(Validation, ReferenceToUnknownStage) {
  auto l = loadText(R"(stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { in: scr.value } }
)");
  EXPECT_TRUE(hasError(l, 3, 38, "no stage named 'scr' (did you mean 'src'"));
}

TEST(Validation, UnknownParameterSuggests) {
  auto l = loadText(R"(stages:
  src: { type: test.source, params: { end_ta: 3 } }
)");
  EXPECT_TRUE(hasError(l, 2, 39, "unknown parameter 'end_ta'"));
  EXPECT_TRUE(hasError(l, 2, 39, "did you mean 'end_at'"));
  EXPECT_TRUE(hasError(l, 2, 39, "parameters: end_at, spin_us"));
}

namespace {
std::string paramsStage(const std::string& params) {
  return "stages:\n  src: { type: test.source }\n  p: { type: test.params, in: { in: src.value }, params: { " + params +
         " } }\n";
}
// Column of the first value in the params map above: "  p: { type: test.params, in: { in: src.value }, params: { "
constexpr int kParamCol = 60;
}  // namespace

TEST(Validation, WrongValueTypes) {
  auto l = loadText(paramsStage("label: x, count: abc"));
  EXPECT_TRUE(hasError(l, 3, kParamCol + 17, "parameter 'count' of stage 'p' (test.params) expects an integer, got 'abc'"));
  l = loadText(paramsStage("label: x, count: 1.5"));
  EXPECT_TRUE(hasError(l, 3, kParamCol + 17, "expects an integer, got '1.5'"));
  l = loadText(paramsStage("label: x, gain: [1]"));
  EXPECT_TRUE(hasError(l, 3, kParamCol + 16, "expects a number, got a list"));
  l = loadText(paramsStage("label: x, flag: 3"));
  EXPECT_TRUE(hasError(l, 3, kParamCol + 16, "expects true or false, got '3'"));
  l = loadText(paramsStage("label: x, weights: 2"));
  EXPECT_TRUE(hasError(l, 3, kParamCol + 19, "expects a list of numbers"));
  l = loadText(paramsStage("label: [a]"));
  EXPECT_TRUE(hasError(l, 3, kParamCol + 7, "expects a string, got a list"));
}

TEST(Validation, ValuesOutOfRange) {
  auto l = loadText(paramsStage("label: x, gain: 12.5"));
  EXPECT_TRUE(hasError(l, 3, kParamCol + 16, "12.5 is out of range [-10, 10] 1"));
  l = loadText(paramsStage("label: x, count: -1"));
  EXPECT_TRUE(hasError(l, 3, kParamCol + 17, "-1 is out of range [0, 100]"));
  l = loadText(paramsStage("label: x, weights: [1, 9, 2]"));
  EXPECT_TRUE(hasError(l, 3, kParamCol + 23, "list item 9 is out of range [0, 5]"));
  l = loadText(paramsStage("label: x, weights: [1, 2]"));
  EXPECT_TRUE(hasError(l, 3, kParamCol + 19, "expects exactly 3 numbers, got 2"));
}

TEST(Validation, ChoicesAreListed) {
  auto l = loadText(paramsStage("label: x, mode: exakt"));
  EXPECT_TRUE(hasError(l, 3, kParamCol + 16, "'exakt' is not one of 'fast', 'exact' or 'robust' (did you mean 'exact'"));
}

TEST(Validation, MissingRequiredParameter) {
  auto l = loadText(paramsStage("gain: 2"));
  EXPECT_TRUE(hasError(l, 3, 3, "stage 'p' (test.params) needs parameter 'label' (string: a required name)"));
}

TEST(Validation, MissingRequiredInput) {
  auto l = loadText(R"(stages:
  src:  { type: test.source }
  add:  { type: test.add, in: { a: src.value } }
)");
  EXPECT_TRUE(hasError(l, 3, 3, "stage 'add' (test.add) needs input 'b'"));
}

TEST(Validation, OutputConnectedToAnInputOfAnotherType) {
  auto l = loadText(R"(stages:
  src:  { type: test.double_source }
  sink: { type: test.sink, in: { in: src.value } }
)");
  EXPECT_TRUE(hasError(l, 3, 38, "input 'in' of stage 'sink' (test.sink) takes 'int', but src.value is 'double'"));
}

TEST(Validation, UnknownResourceAndWrongResourceType) {
  auto l = loadText(R"(resources:
  dev:  { type: test.device }
  link: { type: test.linked, params: { base: dve } }
stages:
  src:  { type: test.source }
  act:  { type: test.actuator, in: { in: src.value }, params: { device: link } }
)");
  EXPECT_TRUE(hasError(l, 3, 46, "no resource named 'dve' under resources:; declared: dev, link (did you mean 'dev'"));
  EXPECT_TRUE(hasError(l, 6, 73, "resource 'link' is a 'test.linked', this parameter needs a 'test.device'"));
}

TEST(Validation, UnknownResourceType) {
  auto l = loadText(R"(resources:
  dev: { type: test.devise }
stages:
  src: { type: test.source }
)");
  EXPECT_TRUE(hasError(l, 2, 16, "unknown resource type 'test.devise' (did you mean 'test.device'"));
}

TEST(Validation, ResourcesAreCreatedAfterThoseTheyName) {
  auto l = loadText(R"(resources:
  link: { type: test.linked, params: { base: dev } }
  dev:  { type: test.device }
stages:
  src:  { type: test.source }
  act:  { type: test.actuator, in: { in: src.value }, params: { device: dev } }
)");
  ASSERT_TRUE(l.ok()) << allErrors(l);
  EXPECT_EQ(l.pipeline->resources[0].name, "dev");
  EXPECT_EQ(l.pipeline->resources[1].name, "link");
}

TEST(Validation, DuplicateNames) {
  auto l = loadText(R"(resources:
  src: { type: test.device }
stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { in: src.value } }
  sink: { type: test.sink, in: { in: src.value } }
)");
  EXPECT_TRUE(hasError(l, 4, 3, "duplicate name 'src' (first at line 2)"));
  EXPECT_TRUE(hasError(l, 6, 3, "duplicate name 'sink' (first at line 5)"));
}

TEST(Validation, DuplicateParameterKey) {
  auto l = loadText(R"(stages:
  src: { type: test.source, params: { end_at: 1, end_at: 2 } }
)");
  EXPECT_TRUE(hasError(l, 2, 50, "duplicate key 'end_at'"));
}

TEST(Validation, ACycleIsReportedWithItsPath) {
  auto l = loadText(R"(stages:
  src: { type: test.source }
  a:   { type: test.add, in: { a: src.value, b: c.out } }
  b:   { type: test.delay, in: { in: a.sum } }
  c:   { type: test.delay, in: { in: b.out } }
)");
  ASSERT_FALSE(l.ok());
  bool found = false;
  for (auto& d : l.errors)
    if (d.message.find("the stages form a cycle: ") != std::string::npos) {
      found = true;
      // the path closes on itself, whichever stage it starts at
      EXPECT_TRUE(d.message.find("a -> b -> c -> a") != std::string::npos ||
                  d.message.find("b -> c -> a -> b") != std::string::npos ||
                  d.message.find("c -> a -> b -> c") != std::string::npos)
          << d.message;
    }
  EXPECT_TRUE(found) << allErrors(l);
}

TEST(Validation, ExactlyOneSource) {
  auto l = loadText(R"(stages:
  one: { type: test.source }
  two: { type: test.double_source }
)");
  EXPECT_TRUE(hasError(l, 3, 3, "exactly one source stage"));
  EXPECT_TRUE(hasError(l, 3, 3, "found 2: one, two"));
}

TEST(Validation, RunOptions) {
  auto l = loadText(R"(stages:
  src: { type: test.source }
run: { frames: -3, max_in_flight: 0, clock: realtim, rate: 5 }
)");
  EXPECT_TRUE(hasError(l, 3, 16, "run.frames expects a whole number >= 0"));
  EXPECT_TRUE(hasError(l, 3, 35, "run.max_in_flight expects a whole number in [1, 64]"));
  EXPECT_TRUE(hasError(l, 3, 45, "run.clock expects 'simulated', 'realtime' or 'source', got 'realtim' (did you mean 'realtime'"));
  EXPECT_TRUE(hasError(l, 3, 54, "unknown run option 'rate'"));
}

TEST(Validation, EveryProblemIsReportedNotJustTheFirst) {
  auto l = loadText(R"(stages:
  src:  { type: test.source, params: { end_at: x } }
  mid:  { type: test.delya, in: { in: src.value } }
  sink: { type: test.sink, in: { in: src.nothing }, params: { throw_at: 1.5 } }
run: { clock: fast }
)");
  ASSERT_FALSE(l.ok());
  EXPECT_EQ(l.errors.size(), 5u) << allErrors(l);
}

TEST(Validation, OverridesChangeParametersAndRunOptions) {
  auto l = loadText(kValid, {"stages.mid.params.max_delay_us=25", "run.frames=99", "run.clock=realtime"});
  ASSERT_TRUE(l.ok()) << allErrors(l);
  EXPECT_EQ(l.pipeline->stages[1].params.at("max_delay_us"), rhecs::ParamValue(25.0));
  EXPECT_EQ(l.pipeline->run.frames, 99u);
  EXPECT_EQ(l.pipeline->run.clock, rhecs::ClockKind::Realtime);
}

TEST(Validation, OverridesAreValidatedLikeTheFile) {
  auto l = loadText(kValid, {"stages.mid.params.max_delay_us=-1"});
  ASSERT_FALSE(l.ok());
  EXPECT_EQ(l.errors[0].loc.str(), "--set stages.mid.params.max_delay_us=-1");
  EXPECT_NE(l.errors[0].message.find("out of range [0, inf]"), std::string::npos);

  l = loadText(kValid, {"stages.mdi.params.x=1"});
  EXPECT_NE(allErrors(l).find("no stage named 'mdi' in the pipeline; stages: src, mid, sink (did you mean 'mid'"),
            std::string::npos)
      << allErrors(l);
  l = loadText(kValid, {"stages.mid.parameters.x=1"});
  EXPECT_NE(allErrors(l).find("cannot override 'stages.mid.parameters.x'"), std::string::npos) << allErrors(l);
  l = loadText(kValid, {"novalue"});
  EXPECT_NE(allErrors(l).find("expected path=value"), std::string::npos);
  l = loadText(kValid, {"stages.mid.params.max_delay_us=[1,"});
  EXPECT_NE(allErrors(l).find("value is not valid YAML"), std::string::npos);
}

TEST(Validation, AnEmptyOverrideDisconnectsOrRestoresTheDefault) {
  auto l = loadText(kValid, {"stages.mid.params.max_delay_us=25", "stages.mid.params.max_delay_us="});
  ASSERT_TRUE(l.ok()) << allErrors(l);
  EXPECT_EQ(l.pipeline->stages[1].params.at("max_delay_us"), rhecs::ParamValue(0.0));
  l = loadText(kValid, {"stages.sink.in.in="});
  EXPECT_TRUE(hasError(l, 5, 3, "needs input 'in'")) << allErrors(l);
}

TEST(Validation, RemovingOneParameterLeavesTheOthersAlone) {
  // Three parameters in the file; the first removed by an override: the other two keep their
  // own values (removing once shifted the YAML nodes along, each taking its neighbour's value).
  auto l = loadText(R"(stages:
  src:  { type: test.source }
  sink: { type: test.sink, in: { in: src.value }, params: { throw_at: 7, sigint_at: 9, sleep_us: 3 } }
)", {"stages.sink.params.throw_at="});
  ASSERT_TRUE(l.ok()) << allErrors(l);
  const auto& p = l.pipeline->stages[1].params;
  EXPECT_EQ(p.at("throw_at"), rhecs::ParamValue(std::int64_t{-1}));  // the default again
  EXPECT_EQ(p.at("sigint_at"), rhecs::ParamValue(std::int64_t{9}));
  EXPECT_EQ(p.at("sleep_us"), rhecs::ParamValue(3.0));
}

TEST(Validation, OverrideCanSwapAStageType) {
  auto l = loadText(kValid, {"stages.mid.type=test.pass"});
  ASSERT_TRUE(l.ok()) << allErrors(l);
  EXPECT_EQ(l.pipeline->stages[1].type->contract.type(), "test.pass");
}

TEST(Validation, DotGraphShowsPortTypes) {
  auto l = loadText(kValid);
  ASSERT_TRUE(l.ok());
  std::string dot = rhecs::toDot(*l.pipeline);
  EXPECT_NE(dot.find("\"src\" -> \"mid\" [label=\"value → in\\nint\"]"), std::string::npos) << dot;
}

TEST(Validation, AtMostEightUpstreamStagesPerJoin) {
  auto pipeline = [](int branches) {
    std::string yaml = "stages:\n  src: { type: test.source }\n";
    std::string ins;
    for (int i = 0; i < branches; ++i) {
      yaml += "  d" + std::to_string(i) + ": { type: test.delay, in: { in: src.value } }\n";
      ins += (i ? ", in" : "in") + std::to_string(i) + ": d" + std::to_string(i) + ".out";
    }
    return yaml + "  m: { type: test.many, in: { " + ins + " } }\n";
  };
  auto l = loadText(pipeline(8));
  EXPECT_TRUE(l.ok()) << allErrors(l);
  l = loadText(pipeline(9));
  EXPECT_TRUE(hasError(l, 12, 3, "takes inputs from 9 different stages; the engine joins at most 8"));
}

// ---- feedback edges and one frame at a time -------------------------------------------------

namespace {
// A feedback edge from a later stage back into an earlier one (line 4).
const char* kLoop = R"(stages:
  src:  { type: test.source }
  loop: { type: test.loopback, in: { in: src.value, prev: late.out@prev } }
  late: { type: test.pass_serial, in: { in: loop.out } }
run: { frames: 5 }
)";
}  // namespace

TEST(Validation, AFeedbackEdgeIsAllowedAndBreaksNoOrder) {
  auto l = loadText(kLoop);
  ASSERT_TRUE(l.ok()) << allErrors(l);
  const auto& p = *l.pipeline;
  EXPECT_EQ(p.stages[1].name, "loop");
  const auto& prev = p.stages[1].inputs.at(1);
  EXPECT_EQ(prev.port, "prev");
  EXPECT_TRUE(prev.previous_frame);
  EXPECT_EQ(p.stages[prev.from_stage].name, "late");
  EXPECT_NE(p.one_frame_at_a_time.find("loop.prev <- late.out@prev"), std::string::npos) << p.one_frame_at_a_time;
  EXPECT_NE(rhecs::toDot(p).find("\"late\" -> \"loop\" [label=\"out → prev @prev\\nint\", style=dashed"), std::string::npos)
      << rhecs::toDot(p);
}

TEST(Validation, AFeedbackGraphRefusesMoreThanOneFrameInFlightAtItsLine) {
  std::string text = kLoop;
  text.replace(text.find("run: { frames: 5 }"), 18, "run: { frames: 5, max_in_flight: 4 }");
  auto l = loadText(text);
  EXPECT_TRUE(hasError(l, 5, 34, "run.max_in_flight is 4, but the graph has a feedback edge (loop.prev <- late.out@prev)"));
  auto set = loadText(kLoop, {"run.max_in_flight=8"});
  ASSERT_EQ(set.errors.size(), 1u) << allErrors(set);
  EXPECT_EQ(set.errors[0].loc.file, "--set run.max_in_flight=8");
  EXPECT_TRUE(loadText(kLoop, {"run.max_in_flight=1"}).ok());
}

TEST(Validation, ACycleWithoutADelayIsStillAnError) {
  std::string text = kLoop;
  text.replace(text.find("late.out@prev"), 13, "late.out");
  auto l = loadText(text);
  EXPECT_TRUE(hasError(l, 3, 3, "the stages form a cycle")) << allErrors(l);
  EXPECT_NE(allErrors(l).find("'stage.port@prev'"), std::string::npos) << "the message says how to close a loop";
}

TEST(Validation, AFeedbackEdgeNeedsAnOptionalInputAndKnownDelay) {
  auto required = loadText(R"(stages:
  src:  { type: test.source }
  loop: { type: test.loopback, in: { in: late.out@prev } }
  late: { type: test.pass_serial, in: { in: src.value } }
)");
  EXPECT_TRUE(hasError(required, 3, 42, "fed back from the previous frame (@prev), which is empty on the first frame"));
  auto delay = loadText(R"(stages:
  src:  { type: test.source }
  loop: { type: test.loopback, in: { in: src.value, prev: loop.out@next } }
)");
  EXPECT_TRUE(hasError(delay, 3, 59, "unknown delay '@next'"));
  // A stage's own previous output is a feedback edge too.
  EXPECT_TRUE(loadText(R"(stages:
  src:  { type: test.source }
  loop: { type: test.loopback, in: { in: src.value, prev: loop.out@prev } }
)").ok());
}

TEST(Validation, StagesThatSenseAndActOnTheWorldRunOneFrameAtATime) {
  const char* text = R"(resources:
  dev: { type: test.device }
stages:
  cam: { type: test.camera }
  act: { type: test.actuator, in: { in: cam.value }, params: { device: dev } }
run: { max_in_flight: 3 }
)";
  auto l = loadText(text);
  EXPECT_TRUE(hasError(l, 6, 23, "the loop closes through the world (act acts on what cam senses)"));
  auto one = loadText(text, {"run.max_in_flight=1"});
  ASSERT_TRUE(one.ok()) << allErrors(one);
  EXPECT_NE(rhecs::toDot(*one.pipeline).find("\"act\" -> \"cam\" [style=dotted"), std::string::npos);
  // A source that does not sense the world (test.source) leaves the actuator free to pipeline.
  EXPECT_TRUE(loadText(R"(resources:
  dev: { type: test.device }
stages:
  src: { type: test.source }
  act: { type: test.actuator, in: { in: src.value }, params: { device: dev } }
run: { max_in_flight: 3 }
)").ok());
}

// ---- rules the contracts state ------------------------------------------------------------

TEST(Validation, ACrossParameterRuleIsReportedAtTheValueGivenLast) {
  auto l = loadText(R"(stages:
  src: { type: test.source }
  det: { type: test.detector, in: { in: src.value }, params: { low: 5, high: 3 } }
)");
  EXPECT_TRUE(hasError(l, 3, 78, "stage 'det' (test.detector): low (5) must not exceed high (3)"));
  auto set = loadText(R"(stages:
  src: { type: test.source }
  det: { type: test.detector, in: { in: src.value } }
)", {"stages.det.params.low=2.5"});
  ASSERT_EQ(set.errors.size(), 1u) << allErrors(set);
  EXPECT_EQ(set.errors[0].loc.file, "--set stages.det.params.low=2.5");
}

TEST(Validation, TheThresholdersIntensityWindowMustBeOrdered) {
  // The project's own detector: intensity_min: 250, intensity_max: 240 fails validation, not start.
  auto l = loadText(R"(resources:
  world: { type: sim.world }
stages:
  cameras: { type: sim.stereo_camera, params: { world: world } }
  tip:     { type: vision.threshold, in: { images: cameras.images },
             params: { feature: fingertip, intensity_min: 250, intensity_max: 240, min_area_px: 20 } }
)");
  EXPECT_TRUE(hasError(l, 6, 79, "intensity_min (250) must not exceed intensity_max (240)"));
}

TEST(Validation, AMergesInputsFollowItsParameterAndTheirNamesMustDiffer) {
  const char* text = R"(stages:
  src: { type: test.source }
  a:   { type: test.detector, in: { in: src.value }, params: { feature: tip } }
  b:   { type: test.detector, in: { in: src.value }, params: { feature: box } }
  c:   { type: test.detector, in: { in: src.value }, params: { feature: tip } }
  all: { type: vision.merge, in: { in0: a.features, in1: b.features, in2: c.features }, params: { inputs: 3 } }
  use: { type: test.feature_sink, in: { features: all.features }, params: { feature: box } }
)";
  auto l = loadText(text);
  EXPECT_TRUE(hasError(l, 6, 75, "inputs 'in0' and 'in2' both carry a feature named 'tip'")) << allErrors(l);
  EXPECT_TRUE(loadText(text, {"stages.c.params.feature=pad"}).ok());
  auto two = loadText(text, {"stages.c.params.feature=pad", "stages.all.params.inputs=2"});
  EXPECT_TRUE(hasError(two, 6, 70, "has no input 'in2'")) << allErrors(two);
  auto four = loadText(text, {"stages.c.params.feature=pad", "stages.all.params.inputs=4"});
  EXPECT_TRUE(hasError(four, 6, 3, "needs input 'in3'")) << allErrors(four);
}

TEST(Validation, AFeatureNamedByAParameterMustReachItsInput) {
  const char* text = R"(stages:
  src: { type: test.source }
  a:   { type: test.detector, in: { in: src.value }, params: { feature: tip } }
  b:   { type: test.detector, in: { in: src.value }, params: { feature: box } }
  all: { type: vision.merge, in: { in0: a.features, in1: b.features } }
  use: { type: test.feature_sink, in: { features: all.features }, params: { feature: tpi } }
)";
  auto l = loadText(text);
  EXPECT_TRUE(hasError(l, 6, 86, "no feature named 'tpi' reaches input 'features' (it carries tip, box) (did you mean 'tip'?)"))
      << allErrors(l);
  EXPECT_TRUE(loadText(text, {"stages.use.params.feature=tip"}).ok());
}

TEST(Validation, MalformedFeedbackReferencesAreErrorsAtTheirValue) {
  for (const char* ref : {"\"@prev\"", "loop.@prev", ".out@prev", "loop.out@prev@prev"}) {
    auto l = loadText(std::string(R"(stages:
  src:  { type: test.source }
  loop: { type: test.loopback, in: { in: src.value, prev: )") + ref + " } }\n");
    ASSERT_FALSE(l.ok()) << ref;
    EXPECT_EQ(l.errors.at(0).loc.line, 3) << ref << "\n" << allErrors(l);
    EXPECT_EQ(l.errors.at(0).loc.col, 59) << ref << "\n" << allErrors(l);
  }
}

TEST(Validation, AStageNeedsAnInputOfThisFrame) {
  auto l = loadText(R"(stages:
  src:  { type: test.source }
  a:    { type: test.pass_serial, in: { in: src.value } }
  sink: { type: test.loopback, in: { in: a.out@prev } }
)");
  // Two errors: a required input may not take @prev, and nothing of this frame reaches `sink`.
  EXPECT_TRUE(hasError(l, 4, 3, "takes all its inputs from the previous frame")) << allErrors(l);
  // An input that fails for another reason does not also count as "all from the previous frame".
  auto typo = loadText(R"(stages:
  src:  { type: test.source }
  loop: { type: test.loopback, in: { in: sr.value, prev: loop.out@prev } }
)");
  ASSERT_EQ(typo.errors.size(), 1u) << allErrors(typo);
  EXPECT_NE(typo.errors[0].message.find("no stage named 'sr'"), std::string::npos);
}

TEST(Validation, AMergeWithABadCountReportsOnlyTheCount) {
  auto l = loadText(R"(stages:
  src: { type: test.source }
  a:   { type: test.detector, in: { in: src.value }, params: { feature: tip } }
  all: { type: vision.merge, in: { in0: a.features }, params: { inputs: 0 } }
)");
  ASSERT_EQ(l.errors.size(), 1u) << allErrors(l);
  EXPECT_TRUE(hasError(l, 4, 73, "parameter 'inputs' of stage 'all' (vision.merge): 0 is out of range [1, 16]"));
}

TEST(Validation, TheFrameRateHasARangeTheClockCanKeep) {
  // 1e-300 Hz once overflowed the realtime clock's frame × period arithmetic (UBSan).
  auto tiny = loadText(kValid, {"run.rate_hz=1e-300"});
  ASSERT_EQ(tiny.errors.size(), 1u) << allErrors(tiny);
  EXPECT_NE(tiny.errors[0].message.find("run.rate_hz expects a number in [0.001, 100000] Hz, got '1e-300'"), std::string::npos);
  EXPECT_TRUE(loadText(kValid, {"run.rate_hz=0.001", "run.clock=realtime"}).ok());
  EXPECT_FALSE(loadText(kValid, {"run.rate_hz=100001"}).ok());
}

TEST(Validation, AWakeAheadIsForTheRealtimeClockAndShorterThanAFrame) {
  auto simulated = loadText(R"(stages:
  src: { type: test.source }
run: { clock: simulated, wake_ahead_us: 200 }
)");
  EXPECT_TRUE(hasError(simulated, 3, 41, "run.wake_ahead_us applies to clock: realtime only")) << allErrors(simulated);
  auto long_one = loadText(R"(stages:
  src: { type: test.source }
run: { clock: realtime, rate_hz: 1000, wake_ahead_us: 1000 }
)");
  EXPECT_TRUE(hasError(long_one, 3, 55, "run.wake_ahead_us is 1000 us, but a frame lasts 1000 us")) << allErrors(long_one);
  auto negative = loadText(kValid, {"run.clock=realtime", "run.wake_ahead_us=-5"});
  EXPECT_FALSE(negative.ok());
  EXPECT_NE(allErrors(negative).find("run.wake_ahead_us expects a number of microseconds >= 0"), std::string::npos) << allErrors(negative);
  EXPECT_TRUE(loadText(kValid, {"run.clock=realtime", "run.rate_hz=60", "run.wake_ahead_us=200"}).ok());
}

TEST(Validation, ASecondYamlDocumentIsAnErrorAtItsStart) {
  auto l = loadText(std::string(kValid) + "---\nstages: {}\n");
  ASSERT_EQ(l.errors.size(), 1u) << allErrors(l);
  EXPECT_TRUE(hasError(l, 8, 1, "a pipeline file holds one YAML document; a second one begins here"));
}

TEST(Validation, AStrayCommaIsAnErrorAtItsPlace) {
  // Found by the fuzz targets (tests/fuzz): yaml-cpp 0.7's LoadAll never returned on a ',' before the document
  // or after its end, taking memory until the machine ran out.
  auto first = loadText("# nothing before it\n\n,\n");
  ASSERT_EQ(first.errors.size(), 1u) << allErrors(first);
  EXPECT_TRUE(hasError(first, 3, 1, "malformed YAML: no value can begin here (a ',' outside [ ] and { }?)")) << allErrors(first);
  auto after = loadText("{ stages: { src: { type: test.source } } } ,\n");
  ASSERT_EQ(after.errors.size(), 1u) << allErrors(after);
  EXPECT_TRUE(hasError(after, 1, 44, "no value can begin here")) << allErrors(after);
  // A second document that is a ',' is a second document, at its ','.
  auto second = loadText(std::string(kValid) + "---\n,\n");
  ASSERT_EQ(second.errors.size(), 1u) << allErrors(second);
  EXPECT_TRUE(hasError(second, 8, 1, "a second one begins here")) << allErrors(second);
}

TEST(Validation, APortTypedByAParameterCarriesTheTypeThePipelineNames) {
  // test.carry's ports carry the type its `packet` parameter names: checked at the edges.
  const std::string ok = R"(stages:
  src:   { type: test.source }
  carry: { type: test.carry, in: { in: src.value } }
  sink:  { type: test.sink, in: { in: carry.out } }
)";
  auto l = loadText(ok);
  ASSERT_TRUE(l.ok()) << allErrors(l);
  EXPECT_EQ(l.pipeline->stages[1].contract.inputs()[0].type, "int");
  EXPECT_EQ(l.pipeline->stages[1].contract.outputs()[0].type, "int");
  // The same stage told to carry doubles: its input no longer takes the source's ints, nor does
  // the sink take its output.
  auto wrong = loadText(ok, {"stages.carry.params.packet=double"});
  EXPECT_TRUE(hasError(wrong, 3, 40, "takes 'double', but src.value is 'int'")) << allErrors(wrong);
  EXPECT_TRUE(hasError(wrong, 4, 39, "takes 'int', but carry.out is 'double'")) << allErrors(wrong);
  // A type not among its choices: refused at the parameter.
  auto unknown = loadText(R"(stages:
  src:   { type: test.source }
  carry: { type: test.carry, in: { in: src.value }, params: { packet: image } }
)");
  EXPECT_TRUE(hasError(unknown, 3, 71, "'image' is not one of 'int' or 'double'")) << allErrors(unknown);
  EXPECT_EQ(unknown.errors.size(), 1u) << "the edge is not reported again: " << allErrors(unknown);
}

TEST(Validation, AContractTypingAPortByAParameterMustDeclareItsChoices) {
  auto problems = [](const rhecs::StageContract& c) {
    std::string all;
    for (const auto& p : rhecs::checkContract(c)) all += p + "\n";
    return all;
  };
  const auto untyped = rhecs::StageContract("x.carry", "").inputTypedBy("in", "packet", "");
  EXPECT_NE(problems(untyped).find("typed by 'packet', which must be a String parameter with a default and the types as its choices"),
            std::string::npos);
  const auto truth = rhecs::StageContract("x.carry", "").outputTypedBy("out", "packet", "")
                         .param("packet", std::string("int"), "").choices({"int", "truth.ground_truth"});
  EXPECT_NE(problems(truth).find("may carry ground truth: declare the stage .evaluation()"), std::string::npos);
  EXPECT_EQ(problems(rhecs::StageContract("x.carry", "").outputTypedBy("out", "packet", "")
                         .param("packet", std::string("int"), "").choices({"int", "truth.ground_truth"}).evaluation()), "");
}
