// The engine: a validated Pipeline → a oneTBB flow graph, run to the end, with clean stops.
#include "rhecs/engine/engine.hpp"

#include <oneapi/tbb/flow_graph.h>
#include <oneapi/tbb/task_arena.h>

#include <array>
#include <chrono>
#include <functional>
#include <mutex>
#include <optional>
#include <thread>
#include <unordered_map>

#include "frame_order.hpp"
#include "rhecs/engine/memory.hpp"

namespace rhecs {

namespace flow = tbb::flow;
using Clock = std::chrono::steady_clock;

namespace {

constexpr std::size_t kMaxUpstreams = 8;   // join arity the engine instantiates
constexpr std::size_t kMaxInputs = 32;

/// What travels on a graph edge: one stage's outputs for one frame. `outputs` is null when the
/// stage did not run on this frame (a required input was absent, or the run is failing);
/// the message still travels so that joins downstream complete and the frame is accounted for.
struct Msg : Handover {
  // One allocation per stage and frame (make_shared of an array): the outputs in the control block.
  using Outputs = std::shared_ptr<const Packet[]>;
  std::uint64_t seq = 0;    // consecutive, per frame that entered the graph (join key, sequencer order)
  std::uint64_t index = 0;  // the source's frame number (gaps where a realtime clock dropped frames)
  double time_s = 0;
  Clock::time_point started{};     // the source stage was called
  Clock::time_point source_out{};  // the source stage returned its outputs (epoch: it gave none)
  Clock::time_point command_out{}; // the latest end of a non-sink stage after the source on this path
  Outputs outputs;

  Msg() { publish(); }
  Msg(std::uint64_t seq_, std::uint64_t index_, double time_s_) : seq(seq_), index(index_), time_s(time_s_) { publish(); }
  // Written out for the Handover (frame_order.hpp): the fields are copied between take and publish.
  Msg(const Msg& o) : Handover(o), outputs(o.outputs) { copyTimes(o), publish(); }
  Msg(Msg&& o) noexcept : Handover(o), outputs(std::move(o.outputs)) { copyTimes(o), publish(); }
  Msg& operator=(const Msg& o) {
    Handover::operator=(o);
    copyTimes(o), outputs = o.outputs;
    return publish(), *this;
  }
  ~Msg() { take(); }
  std::uint64_t key() const { return take(), seq; }
  /// The same frame, without outputs: what a stage starts from.
  Msg following() const {
    Msg m;
    m.copyTimes(*this);
    return m.publish(), m;
  }

 private:
  void copyTimes(const Msg& o) {
    seq = o.seq, index = o.index, time_s = o.time_s;
    started = o.started, source_out = o.source_out, command_out = o.command_out;
  }
};

template <std::size_t>
using MsgAt = Msg;
template <std::size_t... I>
std::tuple<MsgAt<I>...> tupleOf(std::index_sequence<I...>);
template <std::size_t N>
using MsgTuple = decltype(tupleOf(std::make_index_sequence<N>{}));

using Body = std::function<Msg(const Msg* const* upstream)>;

struct GraphNode {
  virtual ~GraphNode() = default;
  virtual flow::receiver<Msg>& input(std::size_t slot) = 0;
  virtual flow::sender<Msg>& output() = 0;
};

/// How a stage's node is built. serial: one call at a time (a stateful stage). ordered: its
/// frames put back in frame order first (a sequencer), needed only when several are in flight.
/// inline_body: the body runs in the thread that hands it the frame, without a task of its own
/// (oneTBB's lightweight policy), when that costs no parallelism: its upstreams feed nothing else.
struct NodeKind {
  bool serial = false, ordered = false, inline_body = false;
};

template <class Policy>
using StageFn = flow::function_node<Msg, Msg, Policy>;

/// A stage fed by one upstream stage.
template <class Policy>
struct SingleInputNode final : GraphNode {
  std::optional<flow::sequencer_node<Msg>> order;
  StageFn<Policy> fn;
  SingleInputNode(flow::graph& g, NodeKind kind, Body body)
      : fn(g, kind.serial ? flow::serial : flow::unlimited, [body = std::move(body)](const Msg& m) {
          m.take();  // before the body is touched: see frame_order.hpp
          const Msg* ups[1] = {&m};
          return body(ups);
        }) {
    if (kind.ordered) {
      order.emplace(g, [](const Msg& m) { return m.key(); });
      flow::make_edge(*order, fn);
    }
  }
  flow::receiver<Msg>& input(std::size_t) override { return order ? static_cast<flow::receiver<Msg>&>(*order) : fn; }
  flow::sender<Msg>& output() override { return fn; }
};

/// A stage fed by N upstream stages: their messages for a frame are joined on the sequence
/// number (key matching), then, for a stateful stage, put back in frame order.
template <std::size_t N, class Policy>
struct JoinInputNode final : GraphNode {
  using Tuple = MsgTuple<N>;
  flow::join_node<Tuple, flow::key_matching<std::uint64_t>> join;
  std::optional<flow::sequencer_node<Tuple>> order;
  flow::function_node<Tuple, Msg, Policy> fn;
  std::array<flow::receiver<Msg>*, N> ports{};

  struct KeyOf {
    std::uint64_t operator()(const Msg& m) const { return m.key(); }
  };
  JoinInputNode(flow::graph& g, NodeKind kind, Body body)
      : JoinInputNode(g, kind, std::move(body), std::make_index_sequence<N>{}) {}
  template <std::size_t... I>
  JoinInputNode(flow::graph& g, NodeKind kind, Body body, std::index_sequence<I...>)
      : join(g, ((void)I, KeyOf{})...), fn(g, kind.serial ? flow::serial : flow::unlimited, [body = std::move(body)](const Tuple& t) {
          return std::apply([&](const auto&... m) {
            (m.take(), ...);  // before the body is touched: see frame_order.hpp
            const Msg* ups[N] = {&m...};
            return body(ups);
          }, t);
        }) {
    if (kind.ordered) {
      order.emplace(g, [](const Tuple& t) { return std::get<0>(t).key(); });
      flow::make_edge(join, *order);
      flow::make_edge(*order, fn);
    } else {
      flow::make_edge(join, fn);
    }
    ((ports[I] = &flow::input_port<I>(join)), ...);
  }
  flow::receiver<Msg>& input(std::size_t slot) override { return *ports[slot]; }
  flow::sender<Msg>& output() override { return fn; }
};

template <class Policy, std::size_t... I>
std::unique_ptr<GraphNode> makeJoin(std::size_t n, flow::graph& g, NodeKind kind, Body body, std::index_sequence<I...>) {
  std::unique_ptr<GraphNode> node;
  ((n == I + 2 ? (node = std::make_unique<JoinInputNode<I + 2, Policy>>(g, kind, body), 0) : 0), ...);
  return node;
}

template <class Policy>
std::unique_ptr<GraphNode> makeNodeWith(std::size_t upstreams, flow::graph& g, NodeKind kind, Body body) {
  if (upstreams == 1) return std::make_unique<SingleInputNode<Policy>>(g, kind, std::move(body));
  return makeJoin<Policy>(upstreams, g, kind, std::move(body), std::make_index_sequence<kMaxUpstreams - 1>{});
}

std::unique_ptr<GraphNode> makeNode(std::size_t upstreams, flow::graph& g, NodeKind kind, Body body) {
  if (kind.inline_body) return makeNodeWith<flow::queueing_lightweight>(upstreams, g, kind, std::move(body));
  return makeNodeWith<flow::queueing>(upstreams, g, kind, std::move(body));
}

struct StageRuntime {
  std::size_t index = 0;  // in Impl::stages; 0 is the source
  const PipelineStage* spec = nullptr;
  const StageContract* contract = nullptr;
  std::unique_ptr<Stage> stage;
  Logger log;
  std::vector<std::size_t> upstreams;  // distinct upstream stages; position = join port
  struct Slot {
    std::size_t upstream = 0, output = 0;
    bool previous_frame = false;  // upstream is then a stage index (its last frame's outputs), not a join port
  };
  std::vector<std::optional<Slot>> input_slots;  // per contract input
  bool reads_back = false;     // an input is another stage's previous frame (@prev)
  bool has_consumers = false;  // a stage reads its outputs through a graph edge (a sink has none)
  std::size_t consumers = 0;   // graph edges out of it (one per consuming stage)
  // Its calls never overlap: the source, a stateful stage, any stage with one frame in flight.
  // Its counters need no lock, and the calls' order is told to ThreadSanitizer (FrameOrder).
  bool serial = false;
  // A stage whose outputs feed back (@prev) keeps its last two frames' outputs, by sequence
  // number: with one frame in flight, frame n reads n − 1's while n's is being written.
  struct Delayed {
    std::uint64_t seq = 0;
    Msg::Outputs outputs;
  };
  bool feeds_back = false;
  // Its outputs a RunWatcher asked for: (output index, the watcher's number for it).
  std::vector<std::pair<std::size_t, std::size_t>> watched;
  std::mutex delayed_mutex;
  Delayed delayed[2];
  std::unique_ptr<GraphNode> node;

  std::mutex stats_mutex;  // a stateless stage's frames may run at once
  LatencyHistogram latency_us;
  std::uint64_t frames = 0, skipped = 0;
  double busy_s = 0;
};

}  // namespace

struct Engine::Impl {
  const Pipeline& pipeline;
  Logger log;  // the engine's own; the stages' share its sink and level
  std::vector<std::shared_ptr<Resource>> resources;
  std::vector<std::unique_ptr<StageRuntime>> stages;

  std::atomic<bool> failed{false};
  std::mutex fail_mutex;
  std::string error;
  bool task_failed = false;  // under fail_mutex; `error` holds the reason
  flow::graph* graph = nullptr;
  const std::atomic<bool>* stop_request = nullptr;
  const std::atomic<bool>* abort_request = nullptr;
  std::atomic<bool> interrupted{false};
  std::atomic<int> in_flight{0};
  std::atomic<bool> source_ended{false};
  std::atomic<std::uint64_t> sourced{0};  ///< frames whose source has run (the wake-ahead's end)
  tbb::task_arena* arena = nullptr;        ///< the graph's, while it runs
  std::atomic<int> spinning{0};           ///< wake-ahead tasks queued or running
  std::atomic<bool> paced{false};         ///< the pacer is done: no frame will come
  Clock::time_point run_start = Clock::now();  ///< when the graph started (clock: source stamps frames from it)
  std::optional<Clock::time_point> run_end;    ///< when it ended (none: it never ran)
  std::atomic<std::uint64_t> entered{0};
  std::uint64_t dropped = 0;
  LatencyHistogram frame_latency_us;
  LatencyHistogram command_latency_us;  // source-out → command-out (RunStats::command_latency)
  FrameOrder order;  // for ThreadSanitizer: the orders oneTBB gives (frame_order.hpp)
  std::size_t clockNode() const { return stages.size(); }
  std::size_t doneNode() const { return stages.size() + 1; }

  std::shared_ptr<RunWatcher> watcher;
  std::shared_ptr<FrameGate> gate;

  Impl(const Pipeline& p, const EngineOptions& o)
      : pipeline(p), log(o.log_sink ? o.log_sink : streamLogSink(stderr), o.log_level, "engine"), watcher(o.watcher), gate(o.gate) {}

  std::string who(const StageRuntime& rt) const {
    return "stage '" + rt.spec->name + "' (" + rt.contract->type() + ")";
  }

  void fail(std::string message) {
    {
      std::lock_guard lock(fail_mutex);
      if (failed.exchange(true)) return;  // the first failure is the one reported
      error = std::move(message);
    }
    if (graph) graph->cancel();
  }

  /// A stage says the run's task failed: the run ends after this frame (the first reason wins).
  void failTask(const StageRuntime& rt, std::optional<std::uint64_t> frame, const std::string& reason) {
    std::lock_guard lock(fail_mutex);
    if (failed || task_failed || interrupted) return;  // a run stopped by the user is interrupted, whatever drains
    task_failed = true;
    error = who(rt) + (frame ? ", frame " + std::to_string(*frame) : std::string(", at the end of the run")) + ": " + reason;
    source_ended = true;
  }

  /// A stop at once: frames in flight go on empty, no stage starts on them.
  bool abortRequested() {
    if (!abort_request || !abort_request->load(std::memory_order_relaxed)) return false;
    interrupted = true;
    return true;
  }

  bool stopRequested() {
    if (failed.load(std::memory_order_relaxed)) return true;
    if (abortRequested()) return true;
    if (stop_request && stop_request->load(std::memory_order_relaxed)) {
      interrupted = true;
      return true;
    }
    return false;
  }

  /// The outputs a feedback edge carries into frame `seq`: its source's of frame seq − 1.
  Msg::Outputs previousOutputs(StageRuntime& from, std::uint64_t seq) {
    if (seq == 0) return nullptr;  // the first frame: an empty packet
    std::lock_guard lock(from.delayed_mutex);
    const auto& d = from.delayed[(seq - 1) & 1];
    return d.seq == seq - 1 ? d.outputs : nullptr;
  }
  Msg remember(StageRuntime& rt, Msg m) {
    if (!rt.watched.empty() && m.outputs)
      for (const auto& [output, port] : rt.watched)
        if (!m.outputs[output].empty()) watcher->output(port, m.index, m.time_s, m.outputs[output]);
    if (rt.feeds_back) {
      std::lock_guard lock(rt.delayed_mutex);
      rt.delayed[m.seq & 1] = {m.seq, m.outputs};
    }
    return m;
  }

  /// Adds to a stage's counters: under its lock only when its frames may run at once.
  template <class Update>
  static void count(StageRuntime& rt, Update update) {
    if (rt.serial) return update();
    std::lock_guard lock(rt.stats_mutex);
    update();
  }

  /// The stage's inputs for this frame into `inputs`; false when a required one is absent.
  bool gatherInputs(StageRuntime& rt, std::uint64_t seq, const Msg* const* ups, const Packet** inputs,
                    Msg::Outputs* fed_back) {
    const auto& ins = rt.contract->inputs();
    for (std::size_t i = 0; i < ins.size(); ++i) {
      inputs[i] = nullptr;
      if (const auto& slot = rt.input_slots[i]) {
        const Packet* from = nullptr;
        if (slot->previous_frame) from = (fed_back[i] = previousOutputs(*stages[slot->upstream], seq)).get();
        else from = ups[slot->upstream]->outputs.get();
        if (from && !from[slot->output].empty()) inputs[i] = &from[slot->output];
      }
      if (!inputs[i] && !ins[i].optional) return false;
    }
    return true;
  }

  /// Runs a stage on one frame; never throws. Its message carries the frame's source-out and
  /// command-out times on (RunStats::command_latency): the two clock reads timing the stage
  /// give them, no others are made.
  Msg runStage(StageRuntime& rt, const Msg& head, const Msg* const* ups, bool* end_of_stream = nullptr) {
    Msg out = head.following();
    for (std::size_t u = 1; u < rt.upstreams.size(); ++u) out.command_out = std::max(out.command_out, ups[u]->command_out);
    if (failed.load(std::memory_order_relaxed) || abortRequested()) return out;
    const Packet* inputs[kMaxInputs];
    std::optional<std::array<Msg::Outputs, kMaxInputs>> fed_back;  // held while the stage runs
    if (rt.reads_back) fed_back.emplace();
    if (!gatherInputs(rt, head.seq, ups, inputs, fed_back ? fed_back->data() : nullptr)) {
      count(rt, [&] { ++rt.skipped; });
      return out;
    }
    auto outputs = std::make_shared<Packet[]>(rt.contract->outputs().size());
    Frame frame(*rt.contract, head.index, head.time_s, inputs, outputs.get(), rt.log);
    const auto t0 = Clock::now();
    try {
      rt.stage->process(frame);
    } catch (const TaskFailure& e) {  // a task failure, not the stage's: the frame's outputs are lost
      failTask(rt, head.index, e.what());
      return out;
    } catch (const std::exception& e) {
      fail(who(rt) + " failed on frame " + std::to_string(head.index) + ": " + e.what());
      return out;
    } catch (...) {
      fail(who(rt) + " failed on frame " + std::to_string(head.index) + ": unknown exception");
      return out;
    }
    const auto t1 = Clock::now();
    const double dt = std::chrono::duration<double>(t1 - t0).count();
    count(rt, [&] { ++rt.frames, rt.busy_s += dt, rt.latency_us.add(dt * 1e6); });
    if (watcher) watcher->stageTimed(rt.index, head.index, dt);
    if (rt.index == 0) out.source_out = t1;
    else if (rt.has_consumers) out.command_out = t1;  // the latest so far: its upstreams ended before it began
    if (!frame.taskFailure().empty()) failTask(rt, head.index, frame.taskFailure());
    if (end_of_stream) *end_of_stream = frame.isEndOfStream();
    else if (frame.isEndOfStream()) source_ended = true;  // a stage ended the run: no new frames
    out.outputs = std::move(outputs);
    return out;
  }

  bool createAll() {
    RunInfo info{pipeline.run.rate_hz, pipeline.run.clock == ClockKind::Realtime, pipeline.run.clock == ClockKind::Source};
    std::map<std::string, std::shared_ptr<Resource>, std::less<>> by_name;
    auto resourcesOf = [&](const std::vector<ParamSpec>& specs, const std::map<std::string, ParamValue, std::less<>>& params) {
      std::map<std::string, std::shared_ptr<Resource>, std::less<>> out;
      for (const ParamSpec& p : specs)
        if (p.type == ParamType::Resource) out[p.name] = by_name.at(std::get<std::string>(params.at(p.name)));
      return out;
    };
    for (const PipelineResource& r : pipeline.resources) {
      try {
        Config cfg(r.name, r.type->contract.type(), r.params, resourcesOf(r.type->contract.params(), r.params), info,
                   log.forSource(r.name));
        auto res = r.type->create(cfg);
        if (!res) throw std::runtime_error("the factory returned nothing");
        by_name[r.name] = res;
        resources.push_back(std::move(res));
      } catch (const std::exception& e) {
        fail("resource '" + r.name + "' (" + r.type->contract.type() + ") failed to start: " + e.what());
        return false;
      }
    }
    for (const PipelineStage& s : pipeline.stages) {
      auto rt = std::make_unique<StageRuntime>();
      rt->spec = &s;
      rt->contract = &s.contract;
      rt->log = log.forSource(s.name);
      try {
        Config cfg(s.name, rt->contract->type(), s.params, resourcesOf(rt->contract->params(), s.params), info, rt->log);
        rt->stage = s.type->create(cfg);
        if (!rt->stage) throw std::runtime_error("the factory returned nothing");
      } catch (const std::exception& e) {
        fail(who(*rt) + " failed to start: " + e.what());
        return false;
      }
      rt->index = stages.size();
      stages.push_back(std::move(rt));
    }
    return true;
  }

  void wire() {
    bool feedback = false;
    for (const PipelineStage& s : pipeline.stages)
      for (const InputBinding& b : s.inputs) feedback = feedback || b.previous_frame;
    if (feedback && pipeline.run.max_in_flight > 1)  // validation refuses it; a pipeline built in code might not
      throw std::logic_error("a feedback edge needs max_in_flight 1, not " + std::to_string(pipeline.run.max_in_flight));
    for (auto& rt : stages) {
      const auto& ins = rt->contract->inputs();
      if (ins.size() > kMaxInputs) throw std::logic_error(who(*rt) + " declares more than 32 inputs");
      rt->input_slots.assign(ins.size(), std::nullopt);
      rt->serial = rt->index == 0 || !rt->contract->isStateless() || pipeline.run.max_in_flight == 1;
      for (const InputBinding& b : rt->spec->inputs) {
        std::size_t port = static_cast<std::size_t>(rt->contract->findInput(b.port) - ins.data());
        if (b.previous_frame) {  // no graph edge: read from the upstream's last frame when this one runs
          rt->input_slots[port] = StageRuntime::Slot{b.from_stage, b.from_output, true};
          stages[b.from_stage]->feeds_back = true;
          rt->reads_back = true;
          continue;
        }
        auto it = std::find(rt->upstreams.begin(), rt->upstreams.end(), b.from_stage);
        std::size_t slot = static_cast<std::size_t>(it - rt->upstreams.begin());
        if (it == rt->upstreams.end()) rt->upstreams.push_back(b.from_stage), ++stages[b.from_stage]->consumers;
        rt->input_slots[port] = StageRuntime::Slot{slot, b.from_output, false};
        stages[b.from_stage]->has_consumers = true;
      }
      if (rt->upstreams.size() > kMaxUpstreams)
        throw std::logic_error(who(*rt) + " joins " + std::to_string(rt->upstreams.size()) +
                               " upstream stages; at most 8 are supported");
    }
    askTheWatcher();
  }

  /// Which outputs the watcher wants, numbered in the order it accepts them.
  void askTheWatcher() {
    if (!watcher) return;
    std::vector<std::string> names;
    for (auto& rt : stages) names.push_back(rt->spec->name);
    watcher->stages(names);
    std::size_t next = 0;
    for (auto& rt : stages) {
      const auto& outs = rt->contract->outputs();
      for (std::size_t o = 0; o < outs.size(); ++o)
        if (watcher->watches({rt->spec->name, outs[o].name, outs[o].type})) rt->watched.emplace_back(o, next++);
    }
  }

  RunResult run(const std::atomic<bool>* stop, const std::atomic<bool>* abort) {
    stop_request = stop, abort_request = abort;
    const auto wall0 = Clock::now();
    if (createAll()) {
      try {
        wire();
        runGraph();
      } catch (const std::exception& e) {
        fail(std::string("engine error: ") + e.what());
      }
    }
    graph = nullptr;
    stopAndClose();
    RunResult result;
    result.stats = statistics(std::chrono::duration<double>(Clock::now() - wall0).count());  // may fail a summary
    result.status = failed ? RunStatus::Failed
                    : task_failed ? RunStatus::TaskFailed
                    : interrupted ? RunStatus::Interrupted
                                  : RunStatus::Completed;
    result.error = error;
    return result;
  }

  /// Safe stop after a failure, a failed task or an interruption: stages downstream first
  /// (actuators are near the end of the graph), then resources. Then every stage's close().
  void stopAndClose() {
    if (failed || interrupted || task_failed) {
      for (auto it = stages.rbegin(); it != stages.rend(); ++it) (*it)->stage->safeStop();
      for (auto it = resources.rbegin(); it != resources.rend(); ++it) (*it)->safeStop();
    }
    for (auto& rt : stages) {
      try {
        rt->stage->close();
      } catch (const TaskFailure& e) {
        failTask(*rt, std::nullopt, e.what());
      } catch (const std::exception& e) {
        fail(who(*rt) + " failed to close: " + e.what());
      }
    }
  }

  RunStats statistics(double wall_s) {
    RunStats st;
    st.pipeline = pipeline.name;
    st.frames = entered;
    st.dropped_frames = dropped;
    st.wall_s = wall_s;
    st.run_s = run_end ? std::chrono::duration<double>(*run_end - run_start).count() : 0;
    st.frames_per_s = st.run_s > 0 ? static_cast<double>(st.frames) / st.run_s : 0;
    const LatencySummary fl = frame_latency_us.summary();
    st.frame_latency_p50_us = fl.p50;
    st.frame_latency_p99_us = fl.p99;
    st.command_latency = LatencyDistribution::of(command_latency_us);
    const ResidentMemory rss = residentMemory();
    st.peak_rss_mb = rss.peak_mb, st.rss_mb = rss.now_mb;
    for (auto& rt : stages) {
      StageStats ss;
      ss.name = rt->spec->name;
      ss.type = rt->contract->type();
      ss.frames = rt->frames;
      ss.skipped = rt->skipped;
      ss.busy_s = rt->busy_s;
      const LatencySummary l = rt->latency_us.summary();
      ss.mean_us = l.mean, ss.p50_us = l.p50, ss.p99_us = l.p99, ss.max_us = l.max;
      try {
        ss.summary = rt->stage->summary();
      } catch (const std::exception& e) {
        fail(who(*rt) + " failed to summarize: " + e.what());
      }
      st.stages.push_back(std::move(ss));
    }
    return st;
  }

  /// A worker's wake-ahead (run.wake_ahead_us): spins until the next frame's source has run, or
  /// until `give_up` (a millisecond after the tick at most), or the end of the run. It reads
  /// atomics only, and its fields are atomics, because the pacer copies it into a oneTBB task
  /// that a worker reads after a hand-over inside libtbb, which ThreadSanitizer cannot see
  /// (happens_before.hpp); atomics it does not report.
  struct SpinUntilSourced {
    std::atomic<Impl*> e;
    std::atomic<std::uint64_t> target;
    std::atomic<Clock::rep> give_up;
    SpinUntilSourced(Impl* impl, std::uint64_t t, Clock::time_point until) : e(impl), target(t), give_up(until.time_since_epoch().count()) {}
    SpinUntilSourced(const SpinUntilSourced& o) : SpinUntilSourced(o.e.load(), o.target.load(), Clock::time_point(Clock::duration(o.give_up.load()))) {}
    void operator()() const {
      Impl& impl = *e.load();
      const Clock::time_point until{Clock::duration(give_up.load())};
      // Only atomics are read (a stop is seen within the millisecond `until` allows at most).
      while (impl.sourced.load(std::memory_order_relaxed) < target.load() && Clock::now() < until && !impl.paced.load()) spinPause();
      impl.spinning.fetch_sub(1);  // the last use of impl
    }
  };
  /// Keeps each of the arena's worker threads busy until the next frame's source has run.
  void wakeWorkersUntilSourced(Clock::time_point give_up) {
    const std::uint64_t next = sourced.load() + 1;
    for (int k = 1; k < arena->max_concurrency(); ++k) spinning.fetch_add(1), arena->enqueue(SpinUntilSourced(this, next, give_up));
  }
  static void spinPause() {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#else
    std::this_thread::yield();
#endif
  }

  /// The frame clock: the number and time of the next frame to start, or none (the run is over).
  /// On the realtime clock it waits for the frame's time, and drops frames it is late for or
  /// that find the graph full. When frame 0, the warm-up, overruns its period, the ticks count
  /// from its end: a first frame takes tens of milliseconds (first allocations, a camera's first
  /// grab), and the five frames it overran at 60 Hz were counted as dropped in every run.
  struct Ticker {
    Impl& e;
    const RunOptions& opt;
    Clock::time_point start = Clock::now();
    Clock::duration period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / opt.rate_hz));
    Clock::duration wake_ahead = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double, std::micro>(opt.wake_ahead_us));
    std::uint64_t next_index = 0, next_seq = 0;

    std::optional<Msg> next() {
      for (;;) {
        if (e.stopRequested() || e.source_ended.load() || (opt.frames && next_seq >= opt.frames)) return std::nullopt;
        if (!awaitGate()) continue;  // stopped while paused: the check above ends the run
        const bool stepped = e.gate && e.gate->paused();  // still paused: this frame is a step's
        const std::uint64_t index = next_index++;
        double time_s = static_cast<double>(index) / opt.rate_hz;
        if (opt.clock == ClockKind::Realtime) {
          // A step is a frame, never a dropped one: it waits for room, and its tick is now.
          if (stepped) {
            if (!awaitRoom()) continue;
            start = Clock::now() - period * static_cast<long>(index);
          } else if (index == 1 && !awaitWarmUp()) {
            continue;
          }
          const auto tick = start + period * static_cast<long>(index);
          if (Clock::now() >= tick + period) {  // we are late: a newer frame exists, this one is gone
            ++e.dropped;
            continue;
          }
          sleepUntil(tick - wake_ahead);
          // Given up after a millisecond at most: the source runs as soon as a thread takes it.
          if (wake_ahead > Clock::duration::zero())
            e.wakeWorkersUntilSourced(tick + std::min<Clock::duration>(period, std::chrono::milliseconds(1)));
          sleepUntil(tick);
          if (e.stopRequested()) continue;
          if (e.in_flight.load() >= opt.max_in_flight) {  // the graph is behind: this frame is lost
            ++e.dropped;
            continue;
          }
          time_s = std::chrono::duration<double>(Clock::now() - start).count();
        }
        e.in_flight.fetch_add(1);
        return Msg{next_seq++, index, time_s};
      }
    }

    /// Waits while the gate holds the run paused; false when the run stopped meanwhile. A
    /// realtime run's ticks then count from now: the paused time drops no frames.
    bool awaitGate() {
      if (!e.gate || e.gate->admit()) return true;
      const auto paused_at = Clock::now();
      while (!e.gate->admit())
        if (e.stopRequested()) return false;
        else std::this_thread::sleep_for(std::chrono::milliseconds(2));
      if (opt.clock == ClockKind::Realtime) start += Clock::now() - paused_at;
      return true;
    }

    /// Waits until the graph has room for a frame; false when the run stopped meanwhile.
    bool awaitRoom() {
      while (e.in_flight.load() >= opt.max_in_flight)
        if (e.stopRequested()) return false;
        else std::this_thread::sleep_for(std::chrono::microseconds(200));
      return true;
    }

    /// Sleeps in slices, so that a stop is seen promptly.
    void sleepUntil(Clock::time_point t) {
      while (Clock::now() < t && !e.stopRequested())
        std::this_thread::sleep_for(std::min<Clock::duration>(t - Clock::now(), std::chrono::milliseconds(10)));
    }

    /// Waits for frame 0 to finish; if it overran its period, restarts the clock so that frame 1
    /// is due now. One that finished within its period leaves the clock as it was: restarted,
    /// frame 1 would be due at once, less than a period after frame 0, and every later tick
    /// early by what frame 0 fell short of a period (a run at 200 Hz ended 3 ms before its last
    /// frame's tick). False when the run stopped meanwhile.
    bool awaitWarmUp() {
      while (e.in_flight.load() > 0 && !e.stopRequested() && !e.source_ended.load())
        std::this_thread::sleep_for(std::chrono::microseconds(200));
      start = std::max(start, Clock::now() - period);
      return !e.stopRequested();
    }
  };

  /// A frame's messages from its sinks, as they reach frame_done.
  struct Arrivals {
    std::size_t count = 0;
    Clock::time_point command_out{};  // the latest of theirs
  };
  /// The frame's command-out time when `m` is its last sink's message; none before.
  static std::optional<Clock::time_point> lastArrival(const Msg& m, std::size_t sinks,
                                                      std::unordered_map<std::uint64_t, Arrivals>& arrivals) {
    if (sinks == 1) return m.command_out;
    Arrivals& a = arrivals[m.seq];
    a.command_out = std::max(a.command_out, m.command_out);
    if (++a.count < sinks) return std::nullopt;
    const Clock::time_point last = a.command_out;
    arrivals.erase(m.seq);
    return last;
  }

  /// A frame has left every sink: its latencies. Source-out → command-out only when the source
  /// gave outputs and a stage after it, not a sink, ran on them.
  void frameDone(const Msg& m, Clock::time_point command_out) {
    frame_latency_us.add(std::chrono::duration<double, std::micro>(Clock::now() - m.started).count());
    if (m.source_out != Clock::time_point{} && command_out > m.source_out)
      command_latency_us.add(std::chrono::duration<double, std::micro>(command_out - m.source_out).count());
  }

  /// The source stage on a tick the clock admitted.
  Msg runSource(const Msg& tick) {
    order.enter(0);
    Msg m = runSourceOn(tick);
    order.leave(0);
    return m;
  }
  Msg runSourceOn(const Msg& tick) {
    StageRuntime& source = *stages.front();
    Msg head = tick;
    head.started = Clock::now();
    // The source paces the run: the frame's time is when the source was asked for it.
    if (pipeline.run.clock == ClockKind::Source) head.time_s = std::chrono::duration<double>(head.started - run_start).count();
    if (source_ended.load()) return remember(source, head);  // admitted before the end was known: passes empty
    bool end_of_stream = false;
    Msg m = runStage(source, head, nullptr, &end_of_stream);
    if (end_of_stream) {
      source_ended = true;
      return remember(source, head);
    }
    if (m.outputs) ++entered;
    return remember(source, m);
  }

  /// A node per stage after the source, and the edges between them; terminal stages into `done`.
  void buildStageNodes(flow::graph& g, flow::sender<Msg>& source_node, flow::receiver<Msg>& done) {
    for (std::size_t i = 1; i < stages.size(); ++i) {
      StageRuntime& rt = *stages[i];
      const bool serial = rt.serial;
      bool inline_body = true;
      for (std::size_t up : rt.upstreams) inline_body = inline_body && stages[up]->consumers == 1;
      // With one frame in flight a stage's calls are already one at a time and in frame order:
      // a serial node's lock and a sequencer would add nothing.
      const bool one_at_a_time = !rt.contract->isStateless() && pipeline.run.max_in_flight > 1;
      const NodeKind kind{one_at_a_time, one_at_a_time, inline_body};
      rt.node = makeNode(rt.upstreams.size(), g, kind, [this, &rt, serial](const Msg* const* ups) {
        if (serial) order.enter(rt.index);
        Msg m = remember(rt, runStage(rt, *ups[0], ups));
        if (serial) order.leave(rt.index);
        return m;
      });
    }
    for (std::size_t i = 1; i < stages.size(); ++i) {
      StageRuntime& rt = *stages[i];
      for (std::size_t slot = 0; slot < rt.upstreams.size(); ++slot) {
        std::size_t up = rt.upstreams[slot];
        flow::sender<Msg>& from = up == 0 ? source_node : stages[up]->node->output();
        flow::make_edge(from, rt.node->input(slot));
      }
      if (!rt.has_consumers) flow::make_edge(rt.node->output(), done);
    }
    if (!stages.front()->has_consumers) flow::make_edge(source_node, done);
  }

  /// The graph runs in a oneTBB arena of its own: the realtime pacer submits frames from outside
  /// any arena, and the thread that waits for the graph must be free to take them, even when its
  /// caller waits inside an isolated region of another arena (a batch run).
  void runGraph() {
    tbb::task_arena graph_arena;
    arena = &graph_arena;
    graph_arena.execute([this] { runGraphInArena(); });
    arena = nullptr;
    run_end = Clock::now();
  }

  /// Waits for the graph to finish; on the realtime clock, paces it from a thread of its own.
  void waitForTheRun(flow::graph& g, Ticker& ticker, flow::receiver<Msg>& source_node) {
    // The realtime clock paces on a thread of its own: sleeping inside a graph node would hold
    // one of oneTBB's workers for the whole run (with one hardware thread, the only one, and the
    // frame it waits for would never run). The ticker admits a frame only while the graph has
    // room (in_flight).
    std::optional<std::thread> pacer;
    if (pipeline.run.clock == ClockKind::Realtime) {
      g.reserve_wait();  // wait_for_all waits for the pacer too
      pacer.emplace([&] {
        while (std::optional<Msg> m = ticker.next()) source_node.try_put(*m);
        g.release_wait();
      });
    }
    g.wait_for_all();
    if (pacer) pacer->join();
    // The wake-ahead tasks are not the graph's: they end within a millisecond of this.
    paced.store(true);
    while (spinning.load() > 0) std::this_thread::yield();
#if defined(__SANITIZE_THREAD__)
    // Each graph task ends with an atomic decrement of the graph's wait count, in oneTBB's headers
    // (so TSan sees it), after all it did; wait_for_all's own read of it is in libtbb.so. Two
    // more atomic updates of that count here take that order in: the tasks' last steps (a
    // node's broadcast after its body) happen before the graph is destroyed.
    g.reserve_wait();
    g.release_wait();
#endif
  }

  void runGraphInArena() {
    run_start = Clock::now();
    flow::graph g;
    graph = &g;
    // The stage nodes belong to this graph: they must go before it does, however we leave.
    struct NodesBeforeGraph {
      std::vector<std::unique_ptr<StageRuntime>>& stages;
      ~NodesBeforeGraph() {
        for (auto& rt : stages) rt->node.reset();
      }
    } nodes_before_graph{stages};
    const bool realtime = pipeline.run.clock == ClockKind::Realtime;
    Ticker ticker{*this, pipeline.run};
    order.init(stages.size() + 2);
    // The simulated and source clocks: the first frame is admitted before the graph runs, the
    // source admits the next ones up to max_in_flight, then a frame is admitted each time one
    // leaves, so the source stage runs only when the graph has room (a camera grabs a frame then,
    // never ahead). Only graph tasks admit once it runs (for ThreadSanitizer: oneTBB's task memory
    // passes between its threads unseen). The lock: the source and frame_done share the clock,
    // and the frames must reach the source in their order.
    std::function<void()> admit;
    // Not lightweight: the frame's task. The source runs in it, never inside the previous frame's.
    flow::function_node<Msg, Msg> source_node(g, flow::serial, [&](const Msg& tick) {
      tick.take();  // before `this` is read: see frame_order.hpp
      Msg m = runSource(tick);
      if (realtime) sourced.fetch_add(1);  // only the realtime wake-ahead waits for it
      if (!realtime && tick.seq + 1 < static_cast<std::uint64_t>(pipeline.run.max_in_flight)) admit();
      return m;
    });
    std::mutex clock_mutex;
    admit = [&] {
      std::lock_guard lock(clock_mutex);
      order.enter(clockNode());
      std::optional<Msg> m = ticker.next();
      order.leave(clockNode());
      if (m) source_node.try_put(*m);  // a task spawned, not the source run here
    };

    // frame_done: the frame has left every terminal stage → it is no longer in flight.
    std::size_t terminals = 0;
    for (auto& rt : stages) terminals += rt->has_consumers ? 0 : 1;
    std::unordered_map<std::uint64_t, Arrivals> arrivals;
    // Lightweight: a few counters, run by the thread of the frame's last stage (no task of its own).
    flow::function_node<Msg, flow::continue_msg, flow::queueing_lightweight> done(g, flow::serial, [&](const Msg& m) {
      m.take();
      order.enter(doneNode());
      struct Leave {
        FrameOrder& order;
        std::size_t node;
        ~Leave() { order.leave(node), order.frameDone(); }
      } leave{order, doneNode()};
      const std::optional<Clock::time_point> command_out = lastArrival(m, terminals, arrivals);
      if (!command_out) return flow::continue_msg();
      frameDone(m, *command_out);
      if (watcher) watcher->frameDone(m.index);
      in_flight.fetch_sub(1);
      if (!realtime) admit();
      return flow::continue_msg();
    });
    buildStageNodes(g, source_node, done);
    if (!realtime) admit();
    waitForTheRun(g, ticker, source_node);
    order.afterRun();
    graph = nullptr;
  }
};

std::string_view toString(RunStatus status) {
  switch (status) {
    case RunStatus::Completed: return "completed";
    case RunStatus::TaskFailed: return "task failed";
    case RunStatus::Failed: return "failed";
    case RunStatus::Interrupted: return "interrupted";
  }
  return "?";
}

Engine::Engine(const Pipeline& pipeline, EngineOptions options) : pipeline_(pipeline), options_(std::move(options)) {}
Engine::~Engine() = default;

RunResult Engine::run(const std::atomic<bool>* stop_request, const std::atomic<bool>* abort_request) {
  impl_ = std::make_unique<Impl>(pipeline_, options_);  // each run starts from fresh stages
  return impl_->run(stop_request, abort_request);
}

}  // namespace rhecs
