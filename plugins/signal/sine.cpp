// signal.sine: a sinusoid sampled at the run's frame rate; the source of a signal pipeline.
#include <cmath>
#include <numbers>

#include "rhecs/rhecs.hpp"

namespace rhecs::signals {

class Sine : public Stage {
 public:
  static StageContract contract() {
    return StageContract("signal.sine", "Source: offset + amplitude * sin(2 pi f t + phase), sampled at run.rate_hz.")
        .output<double>("value", "the signal at the frame's time")
        .param("amplitude", 1.0, "peak amplitude").min(0)
        .param("frequency_hz", 1.0, "frequency").range(0, 1e5).unit("Hz")
        .param("phase_rad", 0.0, "phase at t = 0").unit("rad")
        .param("offset", 0.0, "constant added");
  }
  explicit Sine(const Config& c)
      : amplitude_(c.param<double>("amplitude")), omega_(2 * std::numbers::pi * c.param<double>("frequency_hz")),
        phase_(c.param<double>("phase_rad")), offset_(c.param<double>("offset")) {}

  void process(Frame& f) override { f.out("value", offset_ + amplitude_ * std::sin(omega_ * f.time_s() + phase_)); }

 private:
  double amplitude_, omega_, phase_, offset_;
};

RHECS_REGISTER_STAGE(Sine);
RHECS_PLUGIN(signal) {}

}  // namespace rhecs::signals
