// signal.compare: the error of a measured signal against a reference, for the run summary,
// and optionally a CSV of both.
#include <cmath>
#include <memory>
#include <sstream>

#include "rhecs/rhecs.hpp"

namespace rhecs::signals {

class Compare : public Stage {
 public:
  static StageContract contract() {
    return StageContract("signal.compare", "Sink: RMS and maximum of (measured - reference); optional CSV log.")
        .input<double>("measured", "the signal under test")
        .input<double>("reference", "the truth")
        .param("skip_frames", 0, "frames ignored at the start (transient)").min(0)
        .param("csv", std::string(), "file for 'frame,time_s,reference,measured' rows; empty: none");
  }
  explicit Compare(const Config& c) : skip_(c.param<std::uint64_t>("skip_frames")) {
    if (auto path = c.param<std::string>("csv"); !path.empty()) {
      csv_ = std::make_unique<OutputFile>(path);
      csv_->writeLine("frame,time_s,reference,measured");
    }
  }

  void process(Frame& f) override {
    const double measured = f.in<double>("measured"), reference = f.in<double>("reference");
    if (csv_) {
      std::ostringstream row;
      row << f.index() << ',' << f.time_s() << ',' << reference << ',' << measured;
      csv_->writeLine(row.str());
    }
    if (f.index() < skip_) return;
    const double e = measured - reference;
    sum_sq_ += e * e;
    max_abs_ = std::max(max_abs_, std::abs(e));
    ++n_;
  }
  void close() override {
    if (csv_) csv_->commit();
  }
  Metrics summary() const override {
    return {{"rms_error", n_ ? std::sqrt(sum_sq_ / static_cast<double>(n_)) : 0.0},
            {"max_abs_error", max_abs_},
            {"frames_compared", static_cast<double>(n_)}};
  }

 private:
  std::uint64_t skip_;
  std::unique_ptr<OutputFile> csv_;
  double sum_sq_ = 0, max_abs_ = 0;
  std::uint64_t n_ = 0;
};

RHECS_REGISTER_STAGE(Compare);

}  // namespace rhecs::signals
