// Stages for testing what the tool makes of logging and task outcomes.
#include <string>

#include "rhecs/rhecs.hpp"

namespace rhecs::test {

namespace {

/// Passes its input on and logs an info and a warn line on every `every`-th frame, each with its tag.
class LogLines : public Stage {
 public:
  static StageContract contract() {
    return StageContract("test.logger", "Logs an info and a warn line every N frames.")
        .input<std::int64_t>("in", "value")
        .output<std::int64_t>("out", "the same value")
        .param("every", 1, "log on frames divisible by this").min(1)
        .param("tag", std::string("-"), "ends every line");
  }
  explicit LogLines(const Config& c) : every_(c.param<std::int64_t>("every")), tag_(c.param<std::string>("tag")) {
    c.log().debug("debug at construction, tag " + tag_);
  }
  void process(Frame& f) override {
    if (f.index() % static_cast<std::uint64_t>(every_) == 0) {
      f.log().info("info line, tag " + tag_);
      f.log().warn("warn line, tag " + tag_);
    }
    f.outPacket("out", *f.packet("in"));
  }

 private:
  std::int64_t every_;
  std::string tag_;
};

/// A task that fails at a given frame (Frame::failTask), or never.
class Task : public Stage {
 public:
  static StageContract contract() {
    return StageContract("test.task", "A task that fails on frame fail_at.")
        .input<std::int64_t>("in", "value")
        .param("fail_at", -1, "fail the task on this frame (-1: never)");
  }
  explicit Task(const Config& c) : fail_at_(c.param<std::int64_t>("fail_at")) {}
  void process(Frame& f) override {
    if (static_cast<std::int64_t>(f.index()) == fail_at_) f.failTask("the target was lost at frame " + std::to_string(f.index()));
  }

 private:
  std::int64_t fail_at_;
};

}  // namespace

RHECS_REGISTER_STAGE(LogLines);
RHECS_REGISTER_STAGE(Task);

}  // namespace rhecs::test
