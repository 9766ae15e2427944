// signal.lowpass: first-order IIR low-pass, y += a (x - y) with a = 1 - exp(-2 pi fc / rate).
#include <cmath>
#include <numbers>

#include "rhecs/rhecs.hpp"

namespace rhecs::signals {

class Lowpass : public Stage {
 public:
  static StageContract contract() {
    return StageContract("signal.lowpass", "First-order low-pass filter (exponential smoothing); stateful.")
        .input<double>("in", "signal")
        .output<double>("out", "filtered signal")
        .param("cutoff_hz", 5.0, "-3 dB cut-off frequency").range(1e-6, 1e6).unit("Hz");
  }
  explicit Lowpass(const Config& c)
      : alpha_(1 - std::exp(-2 * std::numbers::pi * c.param<double>("cutoff_hz") / c.run().rate_hz)) {}

  void process(Frame& f) override {
    const double x = f.in<double>("in");
    y_ = primed_ ? y_ + alpha_ * (x - y_) : x;
    primed_ = true;
    f.out("out", y_);
  }

 private:
  double alpha_;
  double y_ = 0;
  bool primed_ = false;
};

RHECS_REGISTER_STAGE(Lowpass);

}  // namespace rhecs::signals
