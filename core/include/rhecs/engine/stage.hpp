#pragma once
// Stage: one processing step of a pipeline. A stage type declares its contract (ports,
// parameters, statefulness) in a static `contract()` function, is constructed from a validated
// Config, and then does one thing per frame in process().
//
//   struct Gain : rhecs::Stage {
//     static rhecs::StageContract contract() {
//       return rhecs::StageContract("signal.gain", "Multiplies a signal by a constant.")
//           .input<double>("in", "signal").output<double>("out", "gain * signal")
//           .param("gain", 1.0, "multiplier").range(-100, 100).stateless();
//     }
//     explicit Gain(const rhecs::Config& c) : gain_(c.param<double>("gain")) {}
//     void process(rhecs::Frame& f) override { f.out("out", gain_ * f.in<double>("in")); }
//     double gain_;
//   };
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "rhecs/engine/contract.hpp"
#include "rhecs/engine/log.hpp"
#include "rhecs/engine/packet.hpp"

namespace rhecs {

/// A stage's named results for the run summary (printed, and in `--stats` JSON).
using Metrics = std::vector<std::pair<std::string, double>>;

/// What a stage sees of one frame: its inputs, and where its outputs go.
class Frame {
 public:
  Frame(const StageContract& contract, std::uint64_t index, double time_s, const Packet* const* inputs, Packet* outputs,
        const Logger& log)
      : contract_(contract), index_(index), time_s_(time_s), inputs_(inputs), outputs_(outputs), log_(log) {}

  /// The source's frame number (counts frames dropped by a realtime clock too).
  std::uint64_t index() const { return index_; }
  /// The frame's time stamp: index / rate_hz on the simulated clock, wall time on realtime.
  double time_s() const { return time_s_; }

  /// A required input. Throws if the port is not declared or holds another type.
  template <class T>
  const T& in(std::string_view port) const {
    const Packet* p = inputs_[inputIndex(port)];
    if (!p || p->empty()) missingInput(port);
    return p->get<T>();
  }
  /// An optional input: nullptr when it is not connected or absent this frame.
  template <class T>
  const T* tryIn(std::string_view port) const {
    const Packet* p = inputs_[inputIndex(port)];
    return (p && !p->empty()) ? &p->get<T>() : nullptr;
  }
  /// The whole packet of an input, for passing a value on without a copy.
  const Packet* packet(std::string_view port) const { return inputs_[inputIndex(port)]; }

  /// Emit an output for this frame. An output not emitted is absent for this frame; stages
  /// downstream that require it skip the frame.
  template <class T>
  void out(std::string_view port, T value) {
    std::size_t i = outputIndex(port);
    checkType(i, PacketTraits<T>::name);
    outputs_[i] = Packet::of<T>(std::move(value));
  }
  void outPacket(std::string_view port, Packet packet) {
    std::size_t i = outputIndex(port);
    checkType(i, packet.typeName());
    outputs_[i] = std::move(packet);
  }

  /// The run ends. From a source: there are no more frames, and this frame's outputs are
  /// discarded. From any other stage (a task is done): this frame's outputs go on downstream,
  /// and no new frame is started.
  void endOfStream() { end_of_stream_ = true; }
  bool isEndOfStream() const { return end_of_stream_; }

  /// The run's task has failed (a phase timed out, the target is unreachable, a feature was
  /// lost): this frame's outputs go on downstream (a hold command reaches the hand), no new
  /// frame starts, devices are stopped safely, and the run ends as failed with `reason`
  /// (`rhecs run` exits 1 and prints it last). The stage itself has not failed: to say that, throw.
  /// From a source, as with endOfStream(), the frame is discarded.
  void failTask(std::string reason) {
    end_of_stream_ = true;
    task_failure_ = std::move(reason);
  }
  const std::string& taskFailure() const { return task_failure_; }

  /// The stage's logger, every line tagged with this frame's number.
  FrameLogger log() const { return FrameLogger(log_, index_); }

 private:
  std::size_t inputIndex(std::string_view port) const;
  std::size_t outputIndex(std::string_view port) const;
  void checkType(std::size_t output, std::string_view type) const;
  [[noreturn]] void missingInput(std::string_view port) const;

  const StageContract& contract_;
  std::uint64_t index_;
  double time_s_;
  const Packet* const* inputs_;
  Packet* outputs_;
  const Logger& log_;
  bool end_of_stream_ = false;
  std::string task_failure_;
};

/// Thrown from Stage::close() by a task that the run left unfinished (it ended after
/// run.frames, or its source ran out, before the task was done): the run ends as a failed task
/// with what() as the reason. Thrown from process(), the same, but the frame's outputs are lost
/// (prefer Frame::failTask there). Interrupted runs (Ctrl-C) stay interrupted.
class TaskFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Stage {
 public:
  virtual ~Stage() = default;
  /// One frame. Throw to fail the run: the engine reports the stage, the frame and what().
  virtual void process(Frame& frame) = 0;
  /// Bring a device to a safe state (an actuator stops, holds). Called after a failed or
  /// interrupted run, possibly from another thread than process(), never concurrently with it.
  virtual void safeStop() noexcept {}
  /// Called once at the end of every run that constructed the stage (flush files, ...).
  virtual void close() {}
  /// Results for the run summary. Called after close().
  virtual Metrics summary() const { return {}; }
};

}  // namespace rhecs
