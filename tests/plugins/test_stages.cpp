// Stages for testing the engine: each records what it sees in the Probe.
#include <chrono>
#include <csignal>
#include <thread>

#include "probe.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/engine/memory.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::test {

namespace {
void spinFor(double us) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double, std::micro>(us);
  while (std::chrono::steady_clock::now() < until) {
  }
}
std::uint64_t mix(std::uint64_t x) {
  x ^= x >> 33;
  x *= 0xff51afd7ed558ccdULL;
  x ^= x >> 33;
  return x;
}
/// Records safeStop and close calls, by stage name.
class Recorded : public Stage {
 public:
  explicit Recorded(const Config& c) : name_(c.name()) {}
  void safeStop() noexcept override { Probe::get().event("safeStop:" + name_); }
  void close() override { Probe::get().event("close:" + name_); }

 protected:
  std::string name_;
};
}  // namespace

class Source : public Recorded {
 public:
  static StageContract contract() { return contractAs("test.source", "Emits the frame number; counts frames in flight."); }
  static StageContract contractAs(const char* type, const char* doc) {
    return StageContract(type, doc)
        .output<std::int64_t>("value", "the frame number")
        .param("end_at", -1, "end of stream at this frame (-1: never)")
        .param("spin_us", 0.0, "busy time per frame").min(0).unit("us");
  }
  explicit Source(const Config& c) : Recorded(c), end_at_(c.param<std::int64_t>("end_at")), spin_us_(c.param<double>("spin_us")) {}
  void process(Frame& f) override {
    if (end_at_ >= 0 && f.index() >= static_cast<std::uint64_t>(end_at_)) return f.endOfStream();
    spinFor(spin_us_);
    Probe::get().seen(name_, f.index(), f.time_s());
    Probe::get().enter();
    f.out("value", static_cast<std::int64_t>(f.index()));
  }

 private:
  std::int64_t end_at_;
  double spin_us_;
};

class DoubleSource : public Recorded {
 public:
  static StageContract contract() {
    return StageContract("test.double_source", "Emits the frame time as a double.").output<double>("value", "time, s");
  }
  using Recorded::Recorded;
  void process(Frame& f) override { f.out("value", f.time_s()); }
};

/// Stateless pass-through with a pseudo-random delay, to scramble frame order.
class Delay : public Recorded {
 public:
  static StageContract contract() {
    return StageContract("test.delay", "Passes the value on after a pseudo-random sleep; may skip frames.")
        .input<std::int64_t>("in", "value")
        .output<std::int64_t>("out", "the same value")
        .param("max_delay_us", 0.0, "upper bound of the sleep").min(0).unit("us")
        .param("skip_every", 0, "emit nothing on frames divisible by this (0: never)").min(0)
        .param("throw_at", -1, "throw on this frame (-1: never)")
        .param("end_at", -1, "end the run after this frame, its output still emitted (-1: never)")
        .stateless();
  }
  explicit Delay(const Config& c)
      : Recorded(c), max_delay_us_(c.param<double>("max_delay_us")), skip_every_(c.param<std::int64_t>("skip_every")),
        throw_at_(c.param<std::int64_t>("throw_at")), end_at_(c.param<std::int64_t>("end_at")) {}
  void process(Frame& f) override {
    Probe::get().beginWork();
    if (static_cast<std::int64_t>(f.index()) == throw_at_) {
      Probe::get().endWork();
      throw std::runtime_error("delay failed on purpose");
    }
    if (max_delay_us_ > 0)
      std::this_thread::sleep_for(std::chrono::duration<double, std::micro>(
          max_delay_us_ * static_cast<double>(mix(f.index() + 1) % 1000) / 1000.0));
    Probe::get().seen(name_, f.index(), f.time_s());
    Probe::get().endWork();
    if (skip_every_ > 0 && f.index() % static_cast<std::uint64_t>(skip_every_) == 0) return;
    f.out("out", f.in<std::int64_t>("in"));
    if (static_cast<std::int64_t>(f.index()) == end_at_) f.endOfStream();
  }

 private:
  double max_delay_us_;
  std::int64_t skip_every_, throw_at_, end_at_;
};

/// Stateless a + b; checks that the join delivered the same frame on both inputs.
class Add : public Recorded {
 public:
  static StageContract contract() {
    return StageContract("test.add", "a + b; throws if a and b come from different frames.")
        .input<std::int64_t>("a", "frame number, one way")
        .input<std::int64_t>("b", "frame number, another way")
        .output<std::int64_t>("sum", "a + b")
        .stateless();
  }
  using Recorded::Recorded;
  void process(Frame& f) override {
    auto a = f.in<std::int64_t>("a"), b = f.in<std::int64_t>("b");
    if (a != b || a != static_cast<std::int64_t>(f.index()))
      throw std::runtime_error("join mismatch: a=" + std::to_string(a) + " b=" + std::to_string(b));
    Probe::get().seen(name_, f.index(), f.time_s());
    f.out("sum", a + b);
  }
};

/// Stateful sink: records the order it sees frames in; can fail or raise SIGINT on a frame.
class Sink : public Recorded {
 public:
  static StageContract contract() {
    return StageContract("test.sink", "Records frames in the order seen (stateful).")
        .input<std::int64_t>("in", "value")
        .optionalInput<std::int64_t>("extra", "optional second value")
        .param("throw_at", -1, "throw on this frame (-1: never)")
        .param("sigint_at", -1, "raise SIGINT on this frame (-1: never)")
        .param("end_at", -1, "end the run after this frame (-1: never)")
        .param("sleep_us", 0.0, "sleep per frame").min(0).unit("us")
        .param("first_sleep_us", 0.0, "sleep on frame 0 instead (a slow first frame)").min(0).unit("us")
        .param("hold_first_until_in_flight", 0, "on frame 0, wait (up to 5 s) until this many frames are in flight").min(0);
  }
  explicit Sink(const Config& c)
      : Recorded(c), throw_at_(c.param<std::int64_t>("throw_at")), sigint_at_(c.param<std::int64_t>("sigint_at")),
        end_at_(c.param<std::int64_t>("end_at")),
        sleep_us_(c.param<double>("sleep_us")), first_sleep_us_(c.param<double>("first_sleep_us")), hold_(c.param<int>("hold_first_until_in_flight")) {}
  void process(Frame& f) override {
    Probe::get().seen(name_, f.index(), f.time_s());
    if (f.index() == 0 && hold_ > 0) {
      const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
      while (Probe::get().inFlight() < hold_ && std::chrono::steady_clock::now() < until)
        std::this_thread::sleep_for(std::chrono::microseconds(50));
    }
    if (f.tryIn<std::int64_t>("extra")) Probe::get().event("extra:" + std::to_string(f.index()));
    const double sleep_us = f.index() == 0 && first_sleep_us_ > 0 ? first_sleep_us_ : sleep_us_;
    if (sleep_us > 0) std::this_thread::sleep_for(std::chrono::duration<double, std::micro>(sleep_us));
    Probe::get().leave();
    if (static_cast<std::int64_t>(f.index()) == sigint_at_) std::raise(SIGINT);
    if (static_cast<std::int64_t>(f.index()) == throw_at_)
      throw std::runtime_error("boom at frame " + std::to_string(f.index()));
    if (static_cast<std::int64_t>(f.index()) == end_at_) f.endOfStream();
    ++count_;
  }
  Metrics summary() const override { return {{"frames_seen", static_cast<double>(count_)}}; }

 private:
  std::int64_t throw_at_, sigint_at_, end_at_;
  double sleep_us_, first_sleep_us_;
  int hold_;
  std::uint64_t count_ = 0;
};

/// Every kind of parameter, for validation tests.
class Params : public Recorded {
 public:
  static StageContract contract() {
    return StageContract("test.params", "Declares one parameter of every kind.")
        .input<std::int64_t>("in", "value")
        .output<double>("out", "gain * value")
        .param("gain", 1.0, "multiplier").range(-10, 10).unit("1")
        .param("count", 3, "a count").range(0, 100)
        .param("flag", false, "a switch")
        .param("mode", std::string("fast"), "how").choices({"fast", "exact", "robust"})
        .param("weights", std::vector<double>{1, 2, 3}, "three weights").size(3).range(0, 5)
        .requiredParam<std::string>("label", "a required name")
        .stateless();
  }
  explicit Params(const Config& c) : Recorded(c), gain_(c.param<double>("gain")) {}
  void process(Frame& f) override { f.out("out", gain_ * static_cast<double>(f.in<std::int64_t>("in"))); }

 private:
  double gain_;
};

/// Trivial stages for the engine benchmark.
class Pass : public Stage {
 public:
  static StageContract contract() {
    return StageContract("test.pass", "Passes the packet on (stateless).")
        .input<std::int64_t>("in", "value").output<std::int64_t>("out", "value").stateless();
  }
  explicit Pass(const Config&) {}
  void process(Frame& f) override { f.outPacket("out", *f.packet("in")); }
};
/// A transport's contract: its ports carry the type its `packet` parameter names.
class Carry : public Stage {
 public:
  static StageContract contract() {
    return StageContract("test.carry", "Passes on a packet of the type `packet` names (stateless).")
        .inputTypedBy("in", "packet", "the packet").outputTypedBy("out", "packet", "the same packet")
        .param("packet", std::string("int"), "the type carried").choices({"int", "double"}).stateless();
  }
  explicit Carry(const Config&) {}
  void process(Frame& f) override { f.outPacket("out", *f.packet("in")); }
};
class PassSerial : public Stage {
 public:
  static StageContract contract() {
    return StageContract("test.pass_serial", "Passes the packet on (stateful).")
        .input<std::int64_t>("in", "value").output<std::int64_t>("out", "value");
  }
  explicit PassSerial(const Config&) {}
  void process(Frame& f) override { f.outPacket("out", *f.packet("in")); }
};
/// A source that keeps nothing (test.source records every frame in the Probe): emits the frame
/// number, and reads the process's resident memory at frames `early` and `late`.
class Rss : public Stage {
 public:
  static StageContract contract() {
    return StageContract("test.rss", "Emits the frame number; reads the resident memory at frames `early` and `late`.")
        .output<std::int64_t>("value", "the frame number")
        .param("early", std::int64_t{0}, "the first frame it reads the RSS at").min(0)
        .param("late", std::int64_t{1}, "the second").min(0);
  }
  explicit Rss(const Config& c) : early_(c.param<std::int64_t>("early")), late_(c.param<std::int64_t>("late")) {}
  void process(Frame& f) override {
    const auto at = static_cast<std::int64_t>(f.index());
    if (at == early_) early_mb_ = residentMemory().now_mb;
    if (at == late_) late_mb_ = residentMemory().now_mb;
    f.out("value", at);
  }
  Metrics summary() const override { return {{"rss_early_mb", early_mb_}, {"rss_late_mb", late_mb_}}; }

 private:
  std::int64_t early_, late_;
  double early_mb_ = NAN, late_mb_ = NAN;
};
class Spin : public Stage {
 public:
  static StageContract contract() {
    return StageContract("test.spin", "Busy-waits, then passes the packet on (stateless).")
        .input<std::int64_t>("in", "value").output<std::int64_t>("out", "value")
        .param("spin_us", 50.0, "busy time per frame").min(0).unit("us").stateless();
  }
  explicit Spin(const Config& c) : spin_us_(c.param<double>("spin_us")) {}
  void process(Frame& f) override {
    spinFor(spin_us_);
    f.outPacket("out", *f.packet("in"));
  }

 private:
  double spin_us_;
};

/// Ten optional inputs, for the join-arity limit.
class Many : public Stage {
 public:
  static StageContract contract() {
    StageContract c("test.many", "Sink with ten optional inputs in0..in9.");
    for (int i = 0; i < 10; ++i) c.optionalInput<std::int64_t>("in" + std::to_string(i), "value");
    return c;
  }
  explicit Many(const Config&) {}
  void process(Frame&) override {}
};

class FailStart : public Stage {
 public:
  static StageContract contract() {
    return StageContract("test.fail_start", "Throws in its constructor.").input<std::int64_t>("in", "value");
  }
  explicit FailStart(const Config&) { throw std::runtime_error("cannot open device /dev/nothing"); }
  void process(Frame&) override {}
};

/// A device-like resource and a stage acting on it.
class Device : public Resource {
 public:
  static ResourceContract contract() {
    return ResourceContract("test.device", "A pretend device; records safeStop.")
        .param("label", std::string("dev"), "name in probe events");
  }
  explicit Device(const Config& c) : label_(c.param<std::string>("label")) { Probe::get().event("open:" + label_); }
  void safeStop() noexcept override { Probe::get().event("safeStop:" + label_); }
  std::string label_;
};

class Linked : public Resource {
 public:
  static ResourceContract contract() {
    return ResourceContract("test.linked", "A resource built on a test.device.")
        .resource("base", "test.device", "the device it uses");
  }
  explicit Linked(const Config& c) : base_(c.resource<Device>("base")) { Probe::get().event("linked:" + base_->label_); }
  std::shared_ptr<Device> base_;
};

class Actuator : public Recorded {
 public:
  static StageContract contract() {
    return StageContract("test.actuator", "Sink that drives a test.device.")
        .input<std::int64_t>("in", "command")
        .resource("device", "test.device", "the device driven")
        .actsOnWorld();
  }
  explicit Actuator(const Config& c) : Recorded(c), device_(c.resource<Device>("device")) {}
  void process(Frame& f) override { Probe::get().seen(name_, f.index(), f.time_s()); }

 private:
  std::shared_ptr<Device> device_;
};

/// A source that senses the world (a camera, for the loop-through-the-world rule).
class Camera : public Source {
 public:
  static StageContract contract() { return contractAs("test.camera", "A test.source that senses the world.").sensesWorld(); }
  using Source::Source;
};

/// Takes a value of this frame and, optionally, one fed back from the previous frame; records
/// what it got ("prev:<frame>:<value>" or "prev:<frame>:none") and emits 10 × in.
class Loopback : public Stage {
 public:
  static StageContract contract() {
    return StageContract("test.loopback", "out = 10 in; records (and logs) the optional `prev` it was given.")
        .input<std::int64_t>("in", "value of this frame")
        .optionalInput<std::int64_t>("prev", "a value of the previous frame")
        .output<std::int64_t>("out", "10 × in");
  }
  explicit Loopback(const Config&) {}
  void process(Frame& f) override {
    const std::int64_t* prev = f.tryIn<std::int64_t>("prev");
    Probe::get().event("prev:" + std::to_string(f.index()) + ":" + (prev ? std::to_string(*prev) : "none"));
    if (prev) f.log().info("fed back " + std::to_string(*prev));
    else f.log().warn("nothing fed back");
    f.out("out", 10 * f.in<std::int64_t>("in"));
  }
};

/// Named points for the name rules: emits one feature named by `feature`.
class Detector : public Stage {
 public:
  static StageContract contract() {
    return StageContract("test.detector", "One feature, named by `feature`, at (frame, frame) in both cameras.")
        .input<std::int64_t>("in", "the frame number")
        .output<PixelFeatures>("features", "the feature").namedBy("feature")
        .param("feature", std::string("marker"), "its name")
        .param("low", 1.0, "a lower bound").param("high", 2.0, "an upper bound").lessOrEqual("low", "high")
        .stateless();
  }
  explicit Detector(const Config& c) : name_(c.param<std::string>("feature")) {}
  void process(Frame& f) override {
    StereoPoint p;
    p.name = name_;
    const double v = static_cast<double>(f.in<std::int64_t>("in"));
    p.at[0] = p.at[1] = Eigen::Vector2d(v, v);
    p.valid[0] = p.valid[1] = true;
    f.out("features", PixelFeatures{{p}});
  }

 private:
  std::string name_;
};

/// Reads one feature by name from its input (the name must reach it).
class FeatureSink : public Stage {
 public:
  static StageContract contract() {
    return StageContract("test.feature_sink", "Reads the feature `feature` from its input.")
        .input<PixelFeatures>("features", "features")
        .param("feature", std::string("marker"), "the feature it reads").featureOn("features");
  }
  explicit FeatureSink(const Config&) {}
  void process(Frame&) override {}
};

/// A stateless stage that is not: it counts its frames in a plain member. Frames run through it
/// in parallel, so this is a data race, there for ThreadSanitizer to find (test_engine.cpp).
class Racy : public Stage {
 public:
  static StageContract contract() {
    return StageContract("test.racy", "Declares itself stateless but counts frames in a member: a data race.")
        .input<std::int64_t>("in", "value")
        .output<std::int64_t>("out", "the count so far")
        .stateless();
  }
  explicit Racy(const Config&) {}
  void process(Frame& f) override {
    const std::int64_t seen = count_;
    std::this_thread::sleep_for(std::chrono::microseconds(500));  // frames overlap here
    count_ = seen + 1;
    f.out("out", count_);
  }

 private:
  std::int64_t count_ = 0;
};

RHECS_PLUGIN(test_stages) {
  registry.addStage<Racy>();
  registry.addStage<Camera>();
  registry.addStage<Loopback>();
  registry.addStage<Detector>();
  registry.addStage<FeatureSink>();
  registry.addStage<Source>();
  registry.addStage<DoubleSource>();
  registry.addStage<Delay>();
  registry.addStage<Add>();
  registry.addStage<Sink>();
  registry.addStage<Params>();
  registry.addStage<Pass>();
  registry.addStage<PassSerial>();
  registry.addStage<Carry>();
  registry.addStage<Spin>();
  registry.addStage<Rss>();
  registry.addStage<FailStart>();
  registry.addStage<Many>();
  registry.addStage<Actuator>();
  registry.addResource<Device>();
  registry.addResource<Linked>();
}

}  // namespace rhecs::test
