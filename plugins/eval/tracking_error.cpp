// eval.tracking_error: how far detected features (px) and triangulated points (mm) are from
// the simulator's truth, per frame (CSV) and over the run (summary).
#include <cmath>
#include <memory>
#include <sstream>
#include <map>

#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::eval {

class TrackingError : public Stage {
 public:
  static StageContract contract() {
    return StageContract("eval.tracking_error",
                         "Evaluation sink: per feature, the pixel error of the detections (both cameras) and the 3-D "
                         "error of the triangulated points against the ground truth; RMS, max and detection rate.")
        .input<GroundTruth>("truth", "the simulator's ground truth")
        .optionalInput<PixelFeatures>("features", "detected features, distorted pixels")
        .optionalInput<WorldPoints>("points", "triangulated points")
        .param("skip_frames", 0, "frames ignored at the start").min(0)
        .param("csv", std::string(), "per-frame errors to this file; empty: none")
        .evaluation();
  }
  explicit TrackingError(const Config& c) : skip_(c.param<std::uint64_t>("skip_frames")) {
    if (auto path = c.param<std::string>("csv"); !path.empty()) {
      csv_ = std::make_unique<OutputFile>(path);
      csv_->writeLine("frame,feature,err1_px,err2_px,err3d_mm");
    }
  }

  void process(Frame& f) override {
    if (f.index() < skip_) return;
    const GroundTruth& truth = f.in<GroundTruth>("truth");
    const PixelFeatures* features = f.tryIn<PixelFeatures>("features");
    const WorldPoints* points = f.tryIn<WorldPoints>("points");
    std::map<std::string, std::array<double, 3>> row;  // NaN where not measured
    if (features)
      for (const StereoPoint& p : features->points) {
        const FeatureTruth* t = truth.find(p.name);
        if (!t) throw std::runtime_error("no ground truth for a feature named '" + p.name + "'");
        auto& r = row.try_emplace(p.name, std::array<double, 3>{NAN, NAN, NAN}).first->second;
        for (int i = 0; i < 2; ++i) {
          Acc& a = acc_[p.name].pixel[i];
          ++a.frames;
          if (!p.valid[i]) continue;
          const double e = (p.at[i] - t->pixel[i]).norm();
          a.add(e);
          r[i] = e;
        }
      }
    if (points)
      for (const WorldPoint& w : points->points) {
        const FeatureTruth* t = truth.find(w.name);
        if (!t) throw std::runtime_error("no ground truth for a point named '" + w.name + "'");
        Acc& a = acc_[w.name].world;
        ++a.frames;
        if (!w.valid) continue;
        const double e = (w.position_m - t->world_m).norm() * 1e3;
        a.add(e);
        row.try_emplace(w.name, std::array<double, 3>{NAN, NAN, NAN}).first->second[2] = e;
      }
    if (csv_)
      for (auto& [name, r] : row) {
        std::ostringstream line;
        line << f.index() << ',' << name << ',' << r[0] << ',' << r[1] << ',' << r[2];
        csv_->writeLine(line.str());
      }
  }
  void close() override {
    if (csv_) csv_->commit();
  }
  Metrics summary() const override {
    Metrics m;
    for (const auto& [name, a] : acc_) {
      for (int i = 0; i < 2; ++i)
        if (a.pixel[i].frames) {
          const std::string k = name + ".cam" + std::to_string(i + 1);
          m.emplace_back(k + ".rms_px", a.pixel[i].rms());
          m.emplace_back(k + ".max_px", a.pixel[i].max);
          m.emplace_back(k + ".detected", a.pixel[i].rate());
        }
      if (a.world.frames) {
        m.emplace_back(name + ".rms_mm", a.world.rms());
        m.emplace_back(name + ".max_mm", a.world.max);
        m.emplace_back(name + ".triangulated", a.world.rate());
      }
    }
    return m;
  }

 private:
  struct Acc {
    std::uint64_t frames = 0, n = 0;
    double sum_sq = 0, max = 0;
    void add(double e) { ++n, sum_sq += e * e, max = std::max(max, e); }
    double rms() const { return n ? std::sqrt(sum_sq / static_cast<double>(n)) : NAN; }
    double rate() const { return frames ? static_cast<double>(n) / static_cast<double>(frames) : 0; }
  };
  struct PerFeature {
    Acc pixel[2], world;
  };
  std::uint64_t skip_;
  std::unique_ptr<OutputFile> csv_;
  std::map<std::string, PerFeature> acc_;
};

RHECS_REGISTER_STAGE(TrackingError);
RHECS_PLUGIN(eval) {}

}  // namespace rhecs::eval
