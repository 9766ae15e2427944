#pragma once
// Probe: what the test stages saw, shared between the test plugin and the tests (it lives in
// its own small shared library, so both sides see one instance).
#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace rhecs::test {

class Probe {
 public:
  static Probe& get();
  void reset();

  void seen(const std::string& stage, std::uint64_t index, double time_s);
  void event(const std::string& what);  // "safeStop:name", "close:name", ...
  void enter();                         // a frame left the source
  void leave();                         // a frame reached a sink

  std::vector<std::uint64_t> order(const std::string& stage);
  std::vector<double> times(const std::string& stage);
  std::vector<std::string> events();
  int maxInFlight() const { return max_in_flight_.load(); }
  int inFlight() const { return in_flight_.load(); }
  int maxConcurrent() const { return max_concurrent_.load(); }
  void beginWork();  // concurrency inside stateless stages
  void endWork();

 private:
  std::mutex mutex_;
  std::map<std::string, std::vector<std::uint64_t>> order_;
  std::map<std::string, std::vector<double>> times_;
  std::vector<std::string> events_;
  std::atomic<int> in_flight_{0}, max_in_flight_{0}, concurrent_{0}, max_concurrent_{0};
};

}  // namespace rhecs::test
