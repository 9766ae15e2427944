// io.pose_log: the system calibration's recording, FOLDER/poses.csv (the format of
// rhecs/domain/system_calibration.hpp: what `rhecs calibrate system FOLDER` reads), a row per
// rest pose, each written whole and flushed (OutputFile). The run's end, interrupted or failed
// included, commits the rows so far; a kill at any instant leaves poses.csv as it was and
// poses.csv.partial with every row written.
#include "rhecs/domain/system_calibration.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::io {

class PoseLog : public Stage {
 public:
  static StageContract contract() {
    return StageContract("io.pose_log",
                         "Sink: the rest poses of control.calibration_poses as FOLDER/poses.csv, header "
                         "pose,q1_rad,q2_rad,q3_rad,u1_px,v1_px,u2_px,v2_px (a camera that did not see the tip: its two "
                         "cells empty), numbers the shortest decimals that read back bit-identical; the input of "
                         "`rhecs calibrate system FOLDER`.")
        .input<FingertipObservation>("observation", "a rest pose's joints and fingertip pixels")
        .param("folder", std::string("recording/calibrate_system"), "the recording's folder (created if missing)");
  }
  explicit PoseLog(const Config& c) : csv_(c.param<std::string>("folder") + "/poses.csv") {
    csv_.writeLine(kObservationCsvHeader);
  }

  void process(Frame& f) override {
    csv_.writeLine(observationCsvRow(f.in<FingertipObservation>("observation")));
    ++rows_;
  }
  void close() override { csv_.commit(); }
  Metrics summary() const override { return {{"rows", static_cast<double>(rows_)}}; }

 private:
  OutputFile csv_;
  std::size_t rows_ = 0;
};

RHECS_REGISTER_STAGE(PoseLog);

}  // namespace rhecs::io
