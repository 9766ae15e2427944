#include "probe.hpp"

namespace rhecs::test {

Probe& Probe::get() {
  static Probe probe;
  return probe;
}

void Probe::reset() {
  std::lock_guard lock(mutex_);
  order_.clear();
  times_.clear();
  events_.clear();
  in_flight_ = max_in_flight_ = concurrent_ = max_concurrent_ = 0;
}

void Probe::seen(const std::string& stage, std::uint64_t index, double time_s) {
  std::lock_guard lock(mutex_);
  order_[stage].push_back(index);
  times_[stage].push_back(time_s);
}

void Probe::event(const std::string& what) {
  std::lock_guard lock(mutex_);
  events_.push_back(what);
}

namespace {
void raiseMax(std::atomic<int>& max, int value) {
  int seen = max.load();
  while (value > seen && !max.compare_exchange_weak(seen, value)) {
  }
}
}  // namespace

void Probe::enter() { raiseMax(max_in_flight_, ++in_flight_); }
void Probe::leave() { --in_flight_; }
void Probe::beginWork() { raiseMax(max_concurrent_, ++concurrent_); }
void Probe::endWork() { --concurrent_; }

std::vector<std::uint64_t> Probe::order(const std::string& stage) {
  std::lock_guard lock(mutex_);
  return order_[stage];
}
std::vector<double> Probe::times(const std::string& stage) {
  std::lock_guard lock(mutex_);
  return times_[stage];
}
std::vector<std::string> Probe::events() {
  std::lock_guard lock(mutex_);
  return events_;
}

}  // namespace rhecs::test
