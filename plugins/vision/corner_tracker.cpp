// vision.corner_tracker: a corner formed by two straight edges, tracked XVision-style (paper §9;
// domain/README.md §4).
// The corner is the vertex of the region between its two edges, and the edges are that region's
// own boundaries (see edge_tracker.hpp): on the box's top front corner, the top/front boundary and
// the front face's left boundary, which meet at the projected 3-D corner.
#include "edge_tracker.hpp"
#include "blob.hpp"
#include "rhecs/rhecs.hpp"

#include <optional>

namespace rhecs::vision {

class CornerTracker : public Stage {
 public:
  static StageContract contract() {
    return StageContract("vision.corner_tracker",
                         "One named corner per camera, where two straight edges meet: each edge searched in a small window "
                         "along its predicted line (the step of the polarity and grey levels learned on the first frame, "
                         "nearest the prediction), its line through the step's sub-pixel positions in the window's two "
                         "halves, the corner at the lines' intersection. A corner not found is reported invalid (never "
                         "the stale position) and searched again from its last position.")
        .input<StereoImages>("images", "grey images of both cameras")
        .optionalInput<PixelFeatures>("seed", "start: seed — a detection of the corner (the feature of the same name, "
                                              "distorted pixels), where the tracker starts, and restarts after a loss")
        .output<PixelFeatures>("features", "the corner, distorted pixels").namedBy("feature")
        .requiredParam<std::string>("feature", "the feature's name (e.g. object_corner)")
        .param("start", std::string("initial_px"),
               "initial_px: from the given pixels, then from the last position after a loss; seed: from the seed "
               "input's detection, on the first frame and after every loss (invalid until one arrives)")
        .choices({"initial_px", "seed"})
        .param("initial_px", std::vector<double>{},
               "start: initial_px — approximate corner pixels u1 v1 u2 v2 (within ~1 px across each edge: the first "
               "frame takes the steps nearest them)")
        .param("edge_angles_rad", std::vector<double>{0.0, 1.5707963267948966},
               "image directions in which the two edges leave the corner (0: +u, π/2: +v)").size(2).unit("rad")
        .param("segment_px", 12.0, "length of each edge window").range(4, 200).unit("px")
        .param("search_px", 8.0, "half-width of the search across each edge (≥ the motion per frame)").range(1, 50).unit("px")
        .param("angle_step_rad", 0.06, "δ: the most an edge's orientation may turn per refinement pass").range(0.001, 0.5).unit("rad")
        .param("min_contrast", 10.0, "smallest intensity step accepted as the edge").range(0, 255).unit("grey levels");
  }
  explicit CornerTracker(const Config& c)
      : name_(c.param<std::string>("feature")), from_seed_(c.param<std::string>("start") == "seed") {
    const auto init = c.param<std::vector<double>>("initial_px"), angles = c.param<std::vector<double>>("edge_angles_rad");
    if (!from_seed_ && init.size() != 4)
      throw ConfigError("initial_px needs 4 numbers (u1 v1 u2 v2) with start: initial_px, got " + std::to_string(init.size()) +
                        "; or set start: seed and connect a seed detection");
    for (int i = 0; i < 2; ++i) {
      for (int e = 0; e < 2; ++e) fresh_[i].edges[e].direction = {std::cos(angles[e]), std::sin(angles[e])};
      if (!from_seed_) fresh_[i].position_px = {init[2 * i], init[2 * i + 1]}, state_[i] = fresh_[i];
    }
    search_.length_px = c.param<double>("segment_px");
    search_.half_width_px = c.param<double>("search_px");
    search_.angle_step_rad = c.param<double>("angle_step_rad");
    search_.min_contrast = c.param<double>("min_contrast");
  }

  void process(Frame& f) override {
    const StereoImages& images = f.in<StereoImages>("images");
    const StereoPoint* seed = from_seed_ ? seedPoint(f.tryIn<PixelFeatures>("seed")) : nullptr;
    StereoPoint p;
    p.name = name_;
    for (int i = 0; i < 2; ++i) {
      if (images.view[i].channels != 1) throw std::runtime_error("vision.corner_tracker needs grey images");
      // Without a lock, a fresh start from the seed (its edges' levels to be learned again).
      if (from_seed_ && !state_[i] && seed && seed->valid[i]) state_[i] = fresh_[i], state_[i]->position_px = seed->at[i];
      if (!state_[i]) continue;
      double contrast = 0;
      if (auto c = trackCorner(asMat(images.view[i]), *state_[i], search_, &contrast)) {
        state_[i] = *c;
        p.at[i] = c->position_px, p.valid[i] = true, p.quality[i] = contrast;
      } else if (from_seed_) {
        state_[i].reset();  // lost: invalid this frame, restarted from the next seed
      }
      // Lost with start: initial_px: invalid this frame (never the stale position), searched again
      // from where it was.
    }
    PixelFeatures out;
    out.points.push_back(std::move(p));
    f.out("features", std::move(out));
  }

 private:
  const StereoPoint* seedPoint(const PixelFeatures* seeds) const {
    if (!seeds) return nullptr;
    for (const StereoPoint& s : seeds->points)
      if (s.name == name_) return &s;
    return nullptr;
  }

  std::string name_;
  bool from_seed_;
  Corner fresh_[2];                   // the edges' directions as configured, nothing learned
  std::optional<Corner> state_[2];    // none: no lock (start: seed)
  EdgeSearch search_;
};

RHECS_REGISTER_STAGE(CornerTracker);

}  // namespace rhecs::vision
