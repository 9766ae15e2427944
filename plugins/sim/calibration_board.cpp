// sim.calibration_board: shows a calibration board to both simulated cameras, one pose a frame
// (board.hpp: the poses, the drawing), over the scene, through the true camera models, with the
// scene renderer's anti-aliasing and pixel noise; the board's true points on a side channel.
// Recorded (io.stereo_recorder), the views are what `rhecs calibrate stereo` takes (issue 14).

#include <array>
#include <sstream>

#include "board.hpp"
#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"
#include "scene.hpp"
#include "world.hpp"

namespace rhecs::sim {

namespace {

BoardLayout layoutFrom(const Config& c) {
  BoardLayout b;
  b.pattern = boardPatternNamed(c.param<std::string>("pattern"));
  const auto size = c.param<std::vector<double>>("size");
  b.cols = static_cast<int>(size[0]), b.rows = static_cast<int>(size[1]);
  if (b.cols != size[0] || b.rows != size[1]) throw ConfigError("size: whole numbers of corners (circles) expected");
  b.spacing_m = c.param<double>("spacing_m");
  b.circle_radius_m = c.param<double>("circle_radius_rel") * b.spacing_m;
  b.border_m = c.param<double>("border_m");
  return b;
}

BoardPoseSequence sequenceFrom(const Config& c) {
  BoardPoseSequence q;
  q.views = c.param<int>("views");
  const auto t = c.param<std::vector<double>>("target_m");
  q.target_m = {t[0], t[1], t[2]};
  q.tilt_rad = c.param<double>("tilt_rad");
  q.roll_rad = c.param<double>("roll_rad");
  q.inner_reach = c.param<double>("inner_reach");
  q.margin_px = c.param<double>("margin_px");
  return q;
}

}  // namespace

class CalibrationBoard : public Stage {
 public:
  static StageContract contract() {
    return StageContract("sim.calibration_board",
                         "Source: a chessboard or circle grid held up in front of a sim.world's cameras, one pose a frame "
                         "(`views` poses, then the run ends), rendered over the scene through the true cameras "
                         "(anti-aliased, Gaussian pixel noise). Untilted the board faces the cameras at target_m; view k is "
                         "tilted by tilt_rad (every third by 0.6 of it) in golden-angle directions, turned by ±roll_rad, "
                         "and moved across the line of sight (directions: Halton numbers) as far as it stays margin_px "
                         "inside both images (every fourth view: inner_reach of that), to spread the views over them.")
        .output<StereoImages>("images", "views of camera 1 and camera 2, 8-bit grey")
        .output<GroundTruth>("truth", "the board's points (corner_N or circle_N, detector order): world and true pixels")
        .resource("world", "sim.world", "the world whose cameras see the board")
        .sensesWorld()
        .param("pattern", std::string("chessboard"), "the board's pattern").choices({"chessboard", "circles"})
        .param("size", std::vector<double>{9, 6}, "inner corners (circles) per row, rows").size(2).range(2, 40)
        .param("spacing_m", 0.028, "the square's side (circles: the centres' spacing)").range(0.002, 0.2).unit("m")
        .param("circle_radius_rel", 0.3, "circles' radius, relative to spacing_m").range(0.05, 0.49)
        .param("border_m", 0.012, "light plate around the pattern").range(0, 0.2).unit("m")
        .param("views", 15, "how many poses (frames)").range(1, 1000)
        .param("target_m", std::vector<double>{0.10, 0.0, 0.03}, "the board's centre at zero offset (default: the workspace centre)")
        .size(3).unit("m")
        .param("tilt_rad", 0.65, "tilt from facing the cameras").range(0, 1.3).unit("rad")
        .param("roll_rad", 0.15, "in-plane turn, alternating sign").range(0, 1.5).unit("rad")
        .param("inner_reach", 0.4, "every fourth view is moved out this fraction of the way, the others all of it").range(0, 1)
        .param("margin_px", 8.0, "the board stays this far inside both images").range(0, 100).unit("px")
        .param("noise_sigma", 2.0, "standard deviation of the pixel noise").range(0, 50).unit("grey levels")
        .param("antialias", 6, "N: edge pixels are averaged over N×N rays").range(1, 16);
  }

  explicit CalibrationBoard(const Config& c)
      : world_(c.resource<SimWorld>("world")),
        renderers_{CameraRenderer(world_->layout(), world_->seed() * 2 + 1), CameraRenderer(world_->layout(), world_->seed() * 2 + 2)},
        board_(layoutFrom(c)),
        noise_sigma_(c.param<double>("noise_sigma")),
        antialias_(c.param<int>("antialias")) {
    try {
      poses_ = boardPoses(sequenceFrom(c), board_, world_->snapshot().rig);
    } catch (const std::invalid_argument& e) {
      throw ConfigError(e.what());
    }
    std::ostringstream line;
    line << poses_.size() << " board poses, " << board_.cols << "x" << board_.rows << " points "
         << board_.spacing_m * 1000 << " mm apart, every one inside both images";
    c.log().info(line.str());
  }

  void process(Frame& f) override {
    if (f.index() >= poses_.size()) {
      f.endOfStream();
      return;
    }
    const SimWorld::Snapshot s = world_->snapshot();
    const Eigen::Isometry3d& pose = poses_[f.index()];
    if (f.log().enabled(LogLevel::Debug)) {
      std::ostringstream line;
      line << "board centre (" << pose.translation().transpose() << ") m, normal (" << pose.linear().col(2).transpose() << ")";
      f.log().debug(line.str());
    }
    StereoImages images;
    forBothViews([&](int i) { renderView(s, pose, i, f.index(), images.view[i]); });
    images.view[0].stamp_s = images.view[1].stamp_s = f.time_s();
    f.out("images", std::move(images));
    f.out("truth", truth(s, pose, f.time_s()));
    ++rendered_;
  }

  Metrics summary() const override { return {{"views_rendered", static_cast<double>(rendered_)}}; }

 private:
  void renderView(const SimWorld::Snapshot& s, const Eigen::Isometry3d& pose, int i, std::uint64_t frame, Image& out) {
    RenderOptions scene;
    scene.noise_sigma = 0;  // the noise goes on once, over the board too
    scene.antialias = antialias_;
    renderers_[i].render(s.rig.camera[i], s.finger, s.scene, scene, frame, out);
    drawBoard(s.rig.camera[i], board_, pose, antialias_, out);
    renderers_[i].addNoise(out, noise_sigma_, frame);
  }

  GroundTruth truth(const SimWorld::Snapshot& s, const Eigen::Isometry3d& pose, double time_s) const {
    GroundTruth t;
    t.time_s = time_s;
    t.joints_rad = s.scene.joints_rad;
    const std::string name = board_.pattern == BoardPattern::Chessboard ? "corner_" : "circle_";
    const std::vector<Eigen::Vector3d> points = board_.points_m();
    for (std::size_t n = 0; n < points.size(); ++n) {
      FeatureTruth ft;
      ft.name = name + std::to_string(n);
      ft.world_m = pose * points[n];
      for (int i = 0; i < 2; ++i) {
        const auto px = s.rig.camera[i].projectPoint(ft.world_m);
        ft.pixel[i] = px.value_or(Eigen::Vector2d(-1, -1));
        ft.visible[i] = px && s.rig.camera[i].inImage(*px);  // the board is drawn over everything
      }
      t.features.push_back(std::move(ft));
    }
    return t;
  }

  std::shared_ptr<SimWorld> world_;
  std::array<CameraRenderer, 2> renderers_;
  BoardLayout board_;
  double noise_sigma_;
  int antialias_;
  std::vector<Eigen::Isometry3d> poses_;
  std::uint64_t rendered_ = 0;
};

RHECS_REGISTER_STAGE(CalibrationBoard);

}  // namespace rhecs::sim
