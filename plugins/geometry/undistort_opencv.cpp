// geometry.undistort_opencv: the OpenCV lens model (k1 k2 p1 p2 k3 on normalised coordinates)
// through cv::undistortPoints: the rig file's own coefficients where it holds that model, else
// the series of its Tsai q (an approximation), or coefficients given explicitly.
#include <opencv2/calib3d.hpp>

#include "rhecs/domain/beliefs.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::geometry {

class UndistortOpenCv : public Stage {
 public:
  static StageContract contract() {
    return StageContract("geometry.undistort_opencv",
                         "Pixels → undistorted sensor coordinates with OpenCV's model (cv::undistortPoints); the camera "
                         "matrix from the believed rig's intrinsics.")
        .input<PixelFeatures>("features", "detected features, distorted pixels")
        .output<SensorFeatures>("features", "the same features, undistorted sensor coordinates (m)").namesFrom()
        .resource("rig", "stereo_rig", "the believed rig (its intrinsics give the camera matrices)")
        .param("coefficients", std::string("rig"),
               "rig: the rig file's own (lens: opencv), else the tsai_series of its q; tsai_series: k1 = −q f², "
               "k2 = 3 q² f⁴, k3 = −12 q³ f⁶ from the rig's q; explicit: dist1, dist2")
        .choices({"rig", "tsai_series", "explicit"})
        .param("dist1", std::vector<double>{0, 0, 0, 0, 0}, "camera 1: k1 k2 p1 p2 k3").size(5)
        .param("dist2", std::vector<double>{0, 0, 0, 0, 0}, "camera 2: k1 k2 p1 p2 k3").size(5)
        .stateless();
  }
  explicit UndistortOpenCv(const Config& c) : rig_(c.resource<StereoRigBelief>("rig")->believedRig()) {
    const std::string from = c.param<std::string>("coefficients");
    for (int i = 0; i < 2; ++i) {
      const TsaiIntrinsics& k = rig_.camera[i].intrinsics();
      K_[i] = cv::Matx33d(k.focalX_px(), 0, k.centre_x_px, 0, k.focalY_px(), k.centre_y_px, 0, 0, 1);
      if (from == "rig" && k.lens == LensModel::OpenCv) {
        dist_[i] = {k.opencv.k1, k.opencv.k2, k.opencv.p1, k.opencv.p2, k.opencv.k3};
      } else if (from != "explicit") {
        if (k.lens == LensModel::OpenCv)
          throw ConfigError("coefficients: tsai_series: camera " + std::to_string(i + 1) +
                            " of the rig holds OpenCV's lens model, not a Tsai q to take the series of (coefficients: rig)");
        const double q = k.kappa_per_m2, f2 = k.focal_m * k.focal_m;
        dist_[i] = {-q * f2, 3 * q * q * f2 * f2, 0, 0, -12 * q * q * q * f2 * f2 * f2};
      } else {
        dist_[i] = c.param<std::vector<double>>(i == 0 ? "dist1" : "dist2");
      }
    }
  }

  void process(Frame& f) override {
    const PixelFeatures& in = f.in<PixelFeatures>("features");
    SensorFeatures out;
    out.points = in.points;
    for (int i = 0; i < 2; ++i) {
      std::vector<cv::Point2d> distorted, normalised;
      std::vector<std::size_t> which;
      for (std::size_t n = 0; n < out.points.size(); ++n)
        if (out.points[n].valid[i]) {
          distorted.emplace_back(out.points[n].at[i].x(), out.points[n].at[i].y());
          which.push_back(n);
        }
      if (distorted.empty()) continue;
      cv::undistortPoints(distorted, normalised, K_[i], dist_[i]);
      const double f_m = rig_.camera[i].intrinsics().focal_m;
      for (std::size_t k = 0; k < which.size(); ++k) out.points[which[k]].at[i] = {normalised[k].x * f_m, normalised[k].y * f_m};
    }
    f.out("features", std::move(out));
  }

 private:
  StereoRig rig_;
  cv::Matx33d K_[2];
  std::vector<double> dist_[2];
};

RHECS_REGISTER_STAGE(UndistortOpenCv);

}  // namespace rhecs::geometry
