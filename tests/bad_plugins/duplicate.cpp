// Registers a stage type the test plugin already has, and one type twice.
#include "rhecs/rhecs.hpp"

namespace {
struct Dup : rhecs::Stage {
  static rhecs::StageContract contract() {
    return rhecs::StageContract("test.source", "clashes with the test plugin").output<double>("v", "v");
  }
  explicit Dup(const rhecs::Config&) {}
  void process(rhecs::Frame&) override {}
};
struct Twice : rhecs::Stage {
  static rhecs::StageContract contract() {
    return rhecs::StageContract("dup.twice", "registered twice").output<double>("v", "v");
  }
  explicit Twice(const rhecs::Config&) {}
  void process(rhecs::Frame&) override {}
};
struct BadContract : rhecs::Stage {
  static rhecs::StageContract contract() {
    return rhecs::StageContract("dup.bad_default", "default outside range")
        .output<double>("v", "v").param("gain", 50.0, "g").range(0, 10);
  }
  explicit BadContract(const rhecs::Config&) {}
  void process(rhecs::Frame&) override {}
};
}  // namespace

RHECS_PLUGIN(duplicate) {
  registry.addStage<Dup>();
  registry.addStage<Twice>();
  registry.addStage<Twice>();
  registry.addStage<BadContract>();
}
