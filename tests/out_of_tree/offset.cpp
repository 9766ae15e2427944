// A minimal out-of-tree stage: adds a constant to a signal.
#include <rhecs/rhecs.hpp>

struct Offset : rhecs::Stage {
  static rhecs::StageContract contract() {
    return rhecs::StageContract("my.offset", "Adds a constant to a signal.")
        .input<double>("in", "signal")
        .output<double>("out", "signal + offset")
        .param("offset", 0.0, "what is added").range(-1e3, 1e3)
        .stateless();
  }
  explicit Offset(const rhecs::Config& c) : offset_(c.param<double>("offset")) {}
  void process(rhecs::Frame& f) override { f.out("out", f.in<double>("in") + offset_); }
  double offset_;
};

RHECS_PLUGIN(my_plugin) { registry.addStage<Offset>(); }
