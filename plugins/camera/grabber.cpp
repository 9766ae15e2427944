#include "grabber.hpp"

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <sstream>
#include <thread>

namespace rhecs::camera {

using Clock = std::chrono::steady_clock;

PairStep pairStep(double first_stamp_s, double second_stamp_s, double tolerance_s) {
  if (std::abs(first_stamp_s - second_stamp_s) <= tolerance_s) return PairStep::Pair;
  return first_stamp_s < second_stamp_s ? PairStep::DropFirst : PairStep::DropSecond;
}

struct Grabber::State {
  std::vector<std::unique_ptr<FrameSource>> sources;
  GrabberOptions options;
  std::mutex mutex;
  std::condition_variable changed;
  std::deque<std::vector<Image>> ready;
  bool ended = false, stop = false, finished = false;
  std::exception_ptr error;
  GrabberCounts counts;

  bool live() const { return sources.front()->live(); }
  /// Reads one frame set; nullopt at the end of a stream.
  std::optional<std::vector<Image>> grabSet();
  std::optional<Image> readOne(std::size_t i) {
    if (!sources[i]->grab()) return std::nullopt;
    return sources[i]->retrieve();
  }
  void run();
  void pace(Clock::time_point start, double first_stamp_s, double stamp_s);
};

std::optional<std::vector<Image>> Grabber::State::grabSet() {
  // Both grab() before either retrieve(): the shutters are as close as the drivers allow.
  for (auto& s : sources)
    if (!s->grab()) return std::nullopt;
  std::vector<Image> set;
  for (auto& s : sources) set.push_back(s->retrieve());
  if (options.split_side_by_side) {
    const Image& both = set.front();
    const int half = both.width / 2;
    std::vector<Image> views(2, Image(half, both.height, both.channels));
    for (int v = 0; v < 2; ++v) {
      for (int y = 0; y < both.height; ++y)
        std::memcpy(views[v].row(y), both.row(y) + static_cast<std::size_t>(v) * half * both.channels,
                    static_cast<std::size_t>(half) * both.channels);
      views[v].stamp_s = both.stamp_s;
    }
    return views;
  }
  while (set.size() == 2) {
    const PairStep step = pairStep(set[0].stamp_s, set[1].stamp_s, options.pair_tolerance_s);
    if (step == PairStep::Pair) break;
    const std::size_t drop = step == PairStep::DropFirst ? 0 : 1;
    {
      std::lock_guard<std::mutex> lock(mutex);
      ++counts.unpaired[drop];
    }
    std::optional<Image> again = readOne(drop);
    if (!again) return std::nullopt;
    set[drop] = std::move(*again);
  }
  return set;
}

void Grabber::State::pace(Clock::time_point start, double first_stamp_s, double stamp_s) {
  const auto due = start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(stamp_s - first_stamp_s));
  std::unique_lock<std::mutex> lock(mutex);
  changed.wait_until(lock, due, [&] { return stop; });
}

void Grabber::State::run() {
  const bool paced = options.delivery == Delivery::Newest && options.pace_files && !live();
  const Clock::time_point start = Clock::now();
  std::optional<double> first_stamp_s;
  try {
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(mutex);
        // Every: at most two sets read ahead, so a file is never read faster than it is used.
        changed.wait(lock, [&] { return stop || options.delivery == Delivery::Newest || ready.size() < 2; });
        if (stop) break;
      }
      std::optional<std::vector<Image>> set = grabSet();
      if (set && paced) {
        if (!first_stamp_s) first_stamp_s = set->front().stamp_s;
        pace(start, *first_stamp_s, set->front().stamp_s);
      }
      std::lock_guard<std::mutex> lock(mutex);
      if (!set) {
        ended = true;
        break;
      }
      if (options.delivery == Delivery::Newest) counts.skipped += ready.size(), ready.clear();
      ready.push_back(std::move(*set));
      changed.notify_all();
    }
  } catch (...) {
    std::lock_guard<std::mutex> lock(mutex);
    error = std::current_exception();
  }
  std::lock_guard<std::mutex> lock(mutex);
  finished = true;
  changed.notify_all();
}

Grabber::Grabber(std::vector<std::unique_ptr<FrameSource>> sources, GrabberOptions options) : state_(std::make_shared<State>()) {
  state_->sources = std::move(sources);
  state_->options = options;
  std::thread([s = state_] { s->run(); }).detach();
}

Grabber::~Grabber() {
  std::unique_lock<std::mutex> lock(state_->mutex);
  state_->stop = true;
  state_->changed.notify_all();
  // A driver that hangs in grab() is not waited for forever: the thread keeps the shared state
  // (and the sources) alive and frees it when the driver returns.
  state_->changed.wait_for(lock, std::chrono::duration<double>(state_->options.timeout_s), [&] { return state_->finished; });
}

std::optional<std::vector<Image>> Grabber::next() {
  State& s = *state_;
  std::unique_lock<std::mutex> lock(s.mutex);
  s.changed.wait_for(lock, std::chrono::duration<double>(s.options.timeout_s),
                                      [&] { return !s.ready.empty() || s.ended || s.error || s.finished; });
  if (!s.ready.empty()) {
    std::vector<Image> set = std::move(s.ready.front());
    s.ready.pop_front();
    ++s.counts.delivered;
    s.changed.notify_all();
    return set;
  }
  if (s.error) std::rethrow_exception(s.error);
  if (s.ended || s.finished) return std::nullopt;
  std::ostringstream what;
  what << names() << ": no frame for " << s.options.timeout_s << " s (timeout_s)";
  throw SourceError(SourceError::Kind::Stalled, what.str());
}

GrabberCounts Grabber::counts() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  return state_->counts;
}

std::string Grabber::names() const {
  std::string out;
  for (const auto& s : state_->sources) out += (out.empty() ? "" : " + ") + s->name();
  return out;
}

}  // namespace rhecs::camera
