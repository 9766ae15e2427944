#include "view_watcher.hpp"

#include <algorithm>
#include <cmath>

namespace rhecs::app::view {

namespace {

Mark markOf(const StereoPoint& p) {
  Mark m;
  m.name = p.name;
  for (int i = 0; i < 2; ++i) m.at_px[i] = p.at[i], m.valid[i] = p.valid[i];
  return m;
}

Mark markOf(const FeatureTruth& t) {
  Mark m;
  m.name = t.name;
  for (int i = 0; i < 2; ++i) m.at_px[i] = t.pixel[i], m.valid[i] = t.visible[i];
  return m;
}

/// The true distance of the tip from the target's true goal (mm); none without a goal or truth.
std::optional<double> trueErrorMm(const GroundTruth& truth, const Target& target, const std::string& tip) {
  const std::optional<Eigen::Vector3d> goal = trueTarget(truth, target);
  const FeatureTruth* at = truth.find(tip);
  if (!goal || !at) return std::nullopt;
  return (at->world_m - *goal).norm() * 1e3;
}

}  // namespace

ViewWatcher::ViewWatcher(std::string tip_feature, std::size_t series_capacity)
    : tip_feature_(std::move(tip_feature)), capacity_(std::max<std::size_t>(series_capacity, 1)) {
  series_.push_back({"image error", "px", {}});
  series_.push_back({"true error", "mm", {}});
}

void ViewWatcher::stages(const std::vector<std::string>& names) {
  std::lock_guard lock(mutex_);
  stages_.clear();
  for (const std::string& n : names) stages_.push_back({n, 0, 0, {}});
}

bool ViewWatcher::watches(const Port& port) {
  const std::string name = std::string(port.stage) + "." + std::string(port.port);
  std::lock_guard lock(mutex_);
  auto accept = [&](Kind kind, std::size_t slot = 0) { return watched_.push_back({kind, slot}), true; };
  if (port.type == PacketTraits<StereoImages>::name || port.type == PacketTraits<Image>::name) {
    image_ports_.push_back(name);
    return accept(Kind::Images, image_ports_.size() - 1);
  }
  if (port.type == PacketTraits<PixelFeatures>::name) return accept(Kind::Features);
  if (port.type == PacketTraits<GroundTruth>::name) return accept(Kind::Truth);
  if (port.type == PacketTraits<Target>::name) return accept(Kind::Target);
  if (port.type == PacketTraits<ControlStatus>::name) return accept(Kind::Status);
  if (port.type == PacketTraits<double>::name) {
    series_.push_back({name, "", {}});
    return accept(Kind::Value, series_.size() - 1);
  }
  return false;
}

void ViewWatcher::output(std::size_t port, std::uint64_t frame_index, double time_s, const Packet& packet) {
  std::lock_guard lock(mutex_);
  const Watched w = watched_.at(port);
  Pending& p = pending_[frame_index];
  FrameView& f = p.frame;
  f.index = frame_index, f.time_s = time_s;
  switch (w.kind) {
    case Kind::Images:
      f.images.resize(image_ports_.size());
      f.images[w.slot] = packet;
      break;
    case Kind::Features:
      for (const StereoPoint& sp : packet.get<PixelFeatures>().points)
        if (std::none_of(f.features.begin(), f.features.end(), [&](const Mark& m) { return m.name == sp.name; }))
          f.features.push_back(markOf(sp));
      break;
    case Kind::Truth: p.truth = packet; break;
    case Kind::Target: f.target = packet.get<Target>(); break;
    case Kind::Status: f.status = packet.get<ControlStatus>(); break;
    case Kind::Value: p.values.emplace_back(w.slot, packet.get<double>()); break;
  }
}

void ViewWatcher::frameDone(std::uint64_t frame_index) {
  {
    std::lock_guard lock(mutex_);
    ++frames_done_;
    auto it = pending_.find(frame_index);
    if (it == pending_.end()) return;  // nothing watched on it (a skipped frame)
    Pending p = std::move(it->second);
    pending_.erase(it);
    FrameView& f = p.frame;
    if (!p.truth.empty()) {
      const GroundTruth& truth = p.truth.get<GroundTruth>();
      for (const FeatureTruth& t : truth.features) f.truth.push_back(markOf(t));
      if (f.target)
        if (auto mm = trueErrorMm(truth, *f.target, tip_feature_)) p.values.emplace_back(true_error_, *mm);
    }
    if (f.status && std::isfinite(f.status->error_px)) p.values.emplace_back(image_error_, f.status->error_px);
    for (const auto& [series, value] : p.values) addToSeries(series, {f.index, f.time_s, value});
    // Frames in flight may finish out of order: the view shows the newest.
    if (!latest_ || f.index > latest_->index) latest_ = std::make_shared<const FrameView>(std::move(f));
  }
  newer_.notify_all();
}

void ViewWatcher::addToSeries(std::size_t series, const SeriesPoint& p) {
  std::deque<SeriesPoint>& points = series_.at(series).points;
  auto at = points.end();
  if (!points.empty() && points.back().frame > p.frame)
    at = std::upper_bound(points.begin(), points.end(), p.frame, [](std::uint64_t f, const SeriesPoint& q) { return f < q.frame; });
  points.insert(at, p);
  if (points.size() > capacity_) points.pop_front();
}

void ViewWatcher::stageTimed(std::size_t stage, std::uint64_t, double seconds) {
  std::lock_guard lock(mutex_);
  if (stage >= stages_.size()) return;
  StageClock& s = stages_[stage];
  ++s.frames, s.last_us = seconds * 1e6, s.us.add(seconds * 1e6);
}

std::vector<std::string> ViewWatcher::imagePorts() const {
  std::lock_guard lock(mutex_);
  return image_ports_;
}

std::shared_ptr<const FrameView> ViewWatcher::latest() const {
  std::lock_guard lock(mutex_);
  return latest_;
}

std::shared_ptr<const FrameView> ViewWatcher::waitNewer(std::optional<std::uint64_t> after, std::chrono::milliseconds timeout) const {
  std::unique_lock lock(mutex_);
  newer_.wait_for(lock, timeout, [&] { return latest_ && (!after || latest_->index > *after); });
  return latest_;
}

std::vector<Series> ViewWatcher::seriesAfter(std::optional<std::uint64_t> after, std::size_t limit) const {
  std::lock_guard lock(mutex_);
  std::vector<Series> out;
  for (const Series& s : series_) {
    Series part{s.name, s.unit, {}};
    auto from = s.points.begin();
    if (after)
      from = std::upper_bound(s.points.begin(), s.points.end(), *after, [](std::uint64_t f, const SeriesPoint& q) { return f < q.frame; });
    if (static_cast<std::size_t>(s.points.end() - from) > limit) from = s.points.end() - static_cast<std::ptrdiff_t>(limit);
    part.points.assign(from, s.points.end());
    out.push_back(std::move(part));
  }
  return out;
}

std::vector<StageTimes> ViewWatcher::stageTimes() const {
  std::lock_guard lock(mutex_);
  std::vector<StageTimes> out;
  for (const StageClock& s : stages_) out.push_back({s.name, s.frames, s.last_us, s.us.summary()});
  return out;
}

std::uint64_t ViewWatcher::framesDone() const {
  std::lock_guard lock(mutex_);
  return frames_done_;
}

}  // namespace rhecs::app::view
