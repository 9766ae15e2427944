// geometry.triangulate_dlt: the linear (DLT) method, cv::triangulatePoints.
#include <opencv2/calib3d.hpp>

#include "rhecs/domain/beliefs.hpp"
#include "rhecs/domain/triangulation.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::geometry {

class TriangulateDlt : public Stage {
 public:
  static StageContract contract() {
    return StageContract("geometry.triangulate_dlt",
                         "3-D point per feature: linear triangulation (cv::triangulatePoints) on normalised coordinates; "
                         "quality = the reprojection error in camera 1, px.")
        .input<SensorFeatures>("features", "undistorted features")
        .output<WorldPoints>("points", "world points")
        .resource("rig", "stereo_rig", "the believed rig")
        .stateless();
  }
  explicit TriangulateDlt(const Config& c) : rig_(c.resource<StereoRigBelief>("rig")->believedRig()) {
    for (int i = 0; i < 2; ++i)  // x_c = Rᵀ x_w + T: P = [Rᵀ | T] on normalised coordinates
      for (int r = 0; r < 3; ++r) {
        for (int k = 0; k < 3; ++k) P_[i](r, k) = rig_.camera[i].pose().R(k, r);
        P_[i](r, 3) = rig_.camera[i].pose().T[r];
      }
  }
  void process(Frame& f) override {
    f.out("points", triangulateEach(f.in<SensorFeatures>("features"), [&](const StereoPoint& p) -> Triangulated {
            const double f1 = rig_.camera[0].intrinsics().focal_m, f2 = rig_.camera[1].intrinsics().focal_m;
            cv::Mat X;
            cv::triangulatePoints(P_[0], P_[1], std::vector<cv::Point2d>{{p.at[0].x() / f1, p.at[0].y() / f1}},
                                  std::vector<cv::Point2d>{{p.at[1].x() / f2, p.at[1].y() / f2}}, X);
            const double w = X.at<double>(3, 0);
            if (!(std::abs(w) > 1e-12)) return {std::nullopt, 0, "point at infinity"};
            const Eigen::Vector3d x(X.at<double>(0, 0) / w, X.at<double>(1, 0) / w, X.at<double>(2, 0) / w);
            auto reprojected = rig_.camera[0].projectUndistorted(x);
            if (!reprojected) return {std::nullopt, 0, "behind camera 1"};
            return {x, (*reprojected - p.at[0]).norm() / rig_.camera[0].intrinsics().pitch_y_m, ""};
          }));
  }

 private:
  StereoRig rig_;
  cv::Matx34d P_[2];
};

RHECS_REGISTER_STAGE(TriangulateDlt);

}  // namespace rhecs::geometry
