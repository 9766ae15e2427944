// signal.noise: adds Gaussian noise drawn from (seed, frame number), so the stage is stateless
// (frames may be processed in parallel, in any order) and a run is reproducible.
#include <cmath>
#include <cstdint>
#include <numbers>

#include "rhecs/rhecs.hpp"

namespace rhecs::signals {

namespace {
// SplitMix64 (Steele, Lea, Flood 2014): a counter-based generator, good enough for noise.
std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}
double unitInterval(std::uint64_t bits) { return (static_cast<double>(bits >> 11) + 0.5) * 0x1.0p-53; }  // (0, 1)
}  // namespace

class Noise : public Stage {
 public:
  static StageContract contract() {
    return StageContract("signal.noise", "Adds zero-mean Gaussian noise (Box-Muller on a counter-based generator).")
        .input<double>("in", "signal")
        .output<double>("out", "signal + noise")
        .param("sigma", 0.1, "standard deviation of the noise").min(0)
        .param("seed", 1, "noise seed; the same seed gives the same noise")
        .stateless();
  }
  explicit Noise(const Config& c) : sigma_(c.param<double>("sigma")), seed_(c.param<std::uint64_t>("seed")) {}

  void process(Frame& f) override {
    const std::uint64_t key = splitmix64(seed_ ^ splitmix64(f.index()));
    const double u1 = unitInterval(splitmix64(key)), u2 = unitInterval(splitmix64(key + 1));
    const double gaussian = std::sqrt(-2 * std::log(u1)) * std::cos(2 * std::numbers::pi * u2);
    f.out("out", f.in<double>("in") + sigma_ * gaussian);
  }

 private:
  double sigma_;
  std::uint64_t seed_;
};

RHECS_REGISTER_STAGE(Noise);

}  // namespace rhecs::signals
