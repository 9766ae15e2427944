// sim.stereo_camera: renders both views of the simulated world each frame, through the true
// camera model (lens distortion included), and reports where every feature truly is.

#include <array>
#include <cmath>

#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"
#include "scene.hpp"
#include "world.hpp"

namespace rhecs::sim {

class StereoCamera : public Stage {
 public:
  static StageContract contract() {
    return StageContract("sim.stereo_camera",
                         "Source: renders the two views of a sim.world at run.rate_hz (anti-aliased, Gaussian pixel noise), "
                         "with the true feature positions on a side channel for evaluation stages.")
        .output<StereoImages>("images", "views of camera 1 and camera 2, 8-bit grey or BGR")
        .output<GroundTruth>("truth", "true 3-D and pixel positions of fingertip, object_marker, object_corner, pad")
        .resource("world", "sim.world", "the world to render")
        .sensesWorld()
        .param("mode", std::string("grey"), "pixel format").choices({"grey", "bgr"})
        .param("noise_sigma", 2.0, "standard deviation of the pixel noise").range(0, 50).unit("grey levels")
        .param("antialias", 3, "N: edge pixels are averaged over N×N rays").range(1, 16)
        .param("render_finger", true, "draw the finger's links (they can occlude the box); the tip marker is always drawn")
        .param("motion_blur_samples", 1, "K > 1: the exposure spans the last frame interval, K renders averaged").range(1, 32);
  }

  explicit StereoCamera(const Config& c)
      : world_(c.resource<SimWorld>("world")),
        renderers_{CameraRenderer(world_->layout(), world_->seed() * 2 + 1), CameraRenderer(world_->layout(), world_->seed() * 2 + 2)} {
    options_.colour = c.param<std::string>("mode") == "bgr";
    options_.noise_sigma = c.param<double>("noise_sigma");
    options_.antialias = c.param<int>("antialias");
    options_.render_finger = c.param<bool>("render_finger");
    blur_samples_ = c.param<int>("motion_blur_samples");
    // The backgrounds and noise tables now, not in the first frame (which a run's rate counts).
    const SimWorld::Snapshot s = world_->snapshot();
    forBothViews([&](int i) { renderers_[i].prepare(s.rig.camera[i], s.scene, options_); });
  }

  void process(Frame& f) override {
    const SimWorld::Snapshot s = world_->snapshot();
    StereoImages images;
    // The two views are independent: render them on two cores.
    forBothViews([&](int i) { renderView(s, i, f.index(), images.view[i]); });
    images.view[0].stamp_s = images.view[1].stamp_s = f.time_s();  // the simulated shutter is the frame's instant
    f.out("images", std::move(images));
    f.out("truth", truth(s, f.time_s()));
  }

 private:
  void renderView(const SimWorld::Snapshot& s, int i, std::uint64_t frame, Image& out) {
    if (blur_samples_ <= 1) {
      renderers_[i].render(s.rig.camera[i], s.finger, s.scene, options_, frame, out);
      return;
    }
    // Motion blur: the shutter is open while the finger moved from its previous joints to now.
    RenderOptions sharp = options_;
    sharp.noise_sigma = 0;
    std::vector<float> sum;
    Image sample;
    for (int k = 0; k < blur_samples_; ++k) {
      SceneState at = s.scene;
      const double a = (k + 0.5) / blur_samples_;
      at.joints_rad = (1 - a) * s.joints_before_rad + a * s.scene.joints_rad;
      renderers_[i].render(s.rig.camera[i], s.finger, at, sharp, frame, sample);
      if (sum.empty()) sum.assign(sample.pixels.size(), 0.0f);
      for (std::size_t p = 0; p < sum.size(); ++p) sum[p] += sample.pixels[p];
    }
    for (std::size_t p = 0; p < sum.size(); ++p)
      sample.pixels[p] = static_cast<std::uint8_t>(std::lround(sum[p] / static_cast<float>(blur_samples_)));
    renderers_[i].addNoise(sample, options_.noise_sigma, frame);
    out = std::move(sample);
  }

  GroundTruth truth(const SimWorld::Snapshot& s, double time_s) const {
    GroundTruth t;
    t.time_s = time_s;
    t.joints_rad = s.scene.joints_rad;
    const FeaturePoints p = featurePoints(s.finger, s.scene);
    const std::pair<const char*, Eigen::Vector3d> named[] = {
        {"fingertip", p.fingertip}, {"object_marker", p.object_marker}, {"object_corner", p.object_corner}, {"pad", p.pad}};
    // The tip marker's centre is inside its sphere: it counts as visible if the sphere is what
    // the ray meets first.
    const double tolerance[] = {world_->layout().marker_radius_m + 1e-3, 1e-3, 1e-3, 1e-3};
    for (int n = 0; n < 4; ++n) {
      FeatureTruth ft;
      ft.name = named[n].first;
      ft.world_m = named[n].second;
      for (int i = 0; i < 2; ++i) {
        auto px = s.rig.camera[i].projectPoint(ft.world_m);
        ft.pixel[i] = px.value_or(Eigen::Vector2d(-1, -1));
        ft.visible[i] = px && renderers_[i].visible(s.rig.camera[i], s.finger, s.scene, ft.world_m, tolerance[n]);
      }
      t.features.push_back(std::move(ft));
    }
    return t;
  }

  std::shared_ptr<SimWorld> world_;
  std::array<CameraRenderer, 2> renderers_;
  RenderOptions options_;
  int blur_samples_ = 1;
};

RHECS_REGISTER_STAGE(StereoCamera);
RHECS_REGISTER_RESOURCE(SimWorld);
RHECS_PLUGIN(sim) {}

}  // namespace rhecs::sim
