#include "feature_tracker.hpp"


#include <array>
#include <cstdio>

#include "rhecs/engine/parallel.hpp"

namespace rhecs::vision {

FeatureTracker::FeatureTracker(const Config& c, std::string stage_type, int channels, std::optional<BlobTrackerRules> grey_rules,
                               std::function<std::pair<int, int>()> window)
    : name_(c.param<std::string>("feature")), stage_type_(std::move(stage_type)), channels_(channels),
      tracking_(c.param<bool>("tracking")), window_(c.param<int>("window_px")), grey_rules_(std::move(grey_rules)),
      window_of_find_(std::move(window)) {
  const auto r = c.param<std::vector<double>>("region_px");
  if (!r.empty() && r.size() != 8)
    throw ConfigError("region_px needs 8 numbers (u0 v0 u1 v1 of camera 1, then of camera 2) or none, got " +
                      std::to_string(r.size()));
  for (std::size_t i = 0; i < 2 && !r.empty(); ++i) {
    const double u0 = r[4 * i], v0 = r[4 * i + 1], u1 = r[4 * i + 2], v1 = r[4 * i + 3];
    if (u1 <= u0 || v1 <= v0)
      throw ConfigError("region_px of camera " + std::to_string(i + 1) + " is empty: needs u0 < u1 and v0 < v1");
    region_[i] = cv::Rect(static_cast<int>(u0), static_cast<int>(v0), static_cast<int>(u1 - u0), static_cast<int>(v1 - v0));
  }
  const auto init = c.param<std::vector<double>>("initial_px");
  if (!init.empty() && init.size() != 4)
    throw ConfigError("initial_px needs 4 numbers (u1 v1 u2 v2) or none, got " + std::to_string(init.size()));
  for (std::size_t i = 0; i < 2 && !init.empty(); ++i) initial_[i] = Eigen::Vector2d(init[2 * i], init[2 * i + 1]);
}

void FeatureTracker::detect(Frame& f, const Find& find) {
  const StereoImages& images = f.in<StereoImages>("images");
  for (const Image& im : images.view)
    if (im.channels != channels_)
      throw std::runtime_error(stage_type_ + " needs " + (channels_ == 1 ? "grey images (sim.stereo_camera mode: grey)"
                                                                         : "BGR images (sim.stereo_camera mode: bgr)"));
  StereoPoint p;
  p.name = name_;
  // The two views on two cores (each has its own tracker and its own slots of p); what they
  // have to say is logged afterwards, camera 1's first, so that the log is the same every run.
  std::array<std::vector<std::string>, 2> notes;
  auto view = [&](int i) {
    const cv::Mat image = asMat(images.view[i]);
    if (grey_rules_ && tracking_) updateGrey(i, image, find, p, notes[i]);
    else updateColour(i, image, find, p);
  };
  forBothViews(view);
  for (const auto& lines : notes)
    for (const std::string& line : lines) f.log().info(line);
  PixelFeatures out;
  out.points.push_back(std::move(p));
  f.out("features", std::move(out));
}

void FeatureTracker::updateGrey(int i, const cv::Mat& view, const Find& find, StereoPoint& p, std::vector<std::string>& notes) {
  TrackResult r;
  if (!blob_[i] || !blob_[i]->started()) {
    // Started at the given pixel, or at the component the detector's pick rule chooses.
    BlobTrackerRules rules = *grey_rules_;
    if (region_[i]) rules.bounds_px = *region_[i];
    blob_[i].emplace(rules);
    if (initial_[i]) {
      r = blob_[i]->start(view, *initial_[i]);
    } else if (auto seed = find(view, searched(i, view), std::nullopt)) {
      const auto [lo, hi] = window_of_find_();
      r = blob_[i]->start(view, *seed, lo, hi);
    } else {
      r.lost_reason = "no component in the detector's window";
    }
    if (!r.found && !initial_[i]) {
      // The pick failed the shape test (at high noise it is a patch of table noise, a quarter
      // of whose pixels fall in the object marker's window at σ = 24): every candidate tried.
      const auto [lo, hi] = window_of_find_();
      const TrackResult s = blob_[i]->startSearch(view, searched(i, view), lo, hi);
      if (s.found) r = s;
      else if (s.lost_reason != r.lost_reason) r.lost_reason += "; " + s.lost_reason;
    }
    if (r.found) {
      const auto [lo, hi] = blob_[i]->window();
      char at[48];
      std::snprintf(at, sizeof at, " at (%.1f, %.1f)", r.blob.centre_px.x(), r.blob.centre_px.y());
      notes.push_back(name_ + " started in camera " + std::to_string(i + 1) + at + ", grey levels " + std::to_string(lo) + "–" +
                      std::to_string(hi));
    }
  } else {
    r = blob_[i]->track(view);
  }
  if (r.found) {
    p.at[i] = r.blob.centre_px, p.valid[i] = true, p.quality[i] = r.blob.area_px;
    if (was_lost_[i]) notes.push_back(name_ + " found again in camera " + std::to_string(i + 1));
  } else if (!was_lost_[i]) {
    notes.push_back(name_ + " lost in camera " + std::to_string(i + 1) + ": " + r.lost_reason);
  }
  was_lost_[i] = !r.found;
}

void FeatureTracker::updateColour(int i, const cv::Mat& view, const Find& find, StereoPoint& p) {
  const cv::Rect all = searched(i, view);
  std::optional<Blob> blob;
  // The first search at initial_px; then at the position predicted from the last two frames.
  std::optional<Eigen::Vector2d> at = last_[i] ? *last_[i] + (previous_[i] ? Eigen::Vector2d(*last_[i] - *previous_[i])
                                                                             : Eigen::Vector2d::Zero())
                                              : found_once_[i] ? std::nullopt : initial_[i];
  if (tracking_ && at) {
    const cv::Rect w(static_cast<int>(at->x()) - window_, static_cast<int>(at->y()) - window_, 2 * window_ + 1, 2 * window_ + 1);
    blob = find(view, all & w, at);
  }
  // The whole image when lost, or first without initial_px.
  if (!blob && (found_once_[i] || !initial_[i] || !tracking_)) blob = find(view, all, std::nullopt);
  if (blob) {
    p.at[i] = blob->centre_px, p.valid[i] = true, p.quality[i] = blob->area_px;
    previous_[i] = last_[i], last_[i] = blob->centre_px, found_once_[i] = true;
  } else {
    previous_[i].reset(), last_[i].reset();
  }
}

}  // namespace rhecs::vision
