// io.feature_log: what the detectors found (and, if connected, what was triangulated), per frame
// and feature, every number the shortest decimal that reads back bit-identical: two runs can be
// compared exactly (a replay against the live run it recorded), or studied offline.
#include <sstream>

#include "recording_format.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::io {

namespace rec = recording;

class FeatureLog : public Stage {
 public:
  static StageContract contract() {
    return StageContract("io.feature_log",
                         "Sink: per frame and detected feature, a CSV row frame,time_s,feature,u1_px,v1_px,valid1,quality1,"
                         "u2_px,v2_px,valid2,quality2,x_m,y_m,z_m,valid3d (the triangulated point of the same name when "
                         "`points` is connected, else empty), numbers the shortest decimals that read back bit-identical.")
        .input<PixelFeatures>("features", "detected features, distorted pixels")
        .optionalInput<WorldPoints>("points", "triangulated points")
        .param("csv", std::string("recording/features.csv"), "the CSV file");
  }
  explicit FeatureLog(const Config& c) : csv_(c.param<std::string>("csv")) {
    csv_.writeLine("frame,time_s,feature,u1_px,v1_px,valid1,quality1,u2_px,v2_px,valid2,quality2,x_m,y_m,z_m,valid3d");
  }

  void process(Frame& f) override {
    const PixelFeatures& features = f.in<PixelFeatures>("features");
    const WorldPoints* points = f.tryIn<WorldPoints>("points");
    for (const StereoPoint& p : features.points) {
      std::ostringstream row;
      row << f.index() << ',' << rec::number(f.time_s()) << ',' << p.name;
      for (int i = 0; i < 2; ++i)
        row << ',' << rec::number(p.at[i].x()) << ',' << rec::number(p.at[i].y()) << ',' << p.valid[i] << ','
            << rec::number(p.quality[i]);
      if (const WorldPoint* w = points ? points->find(p.name) : nullptr)
        row << ',' << rec::number(w->position_m.x()) << ',' << rec::number(w->position_m.y()) << ','
            << rec::number(w->position_m.z()) << ',' << w->valid;
      else
        row << ",,,,";
      csv_.writeLine(row.str());
    }
  }
  void close() override { csv_.commit(); }

 private:
  OutputFile csv_;
};

RHECS_REGISTER_STAGE(FeatureLog);

}  // namespace rhecs::io
