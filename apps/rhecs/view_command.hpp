#pragma once
// `rhecs run FILE --view [ADDR:PORT]`: the live view's part of a run.
#include <atomic>
#include <memory>
#include <optional>
#include <string>

#include "rhecs/engine/engine.hpp"
#include "view/live_view.hpp"

namespace rhecs::app {

/// A run's live view: the watcher the engine feeds, the gate its controls steer, the server.
class ViewSession {
 public:
  /// Serves the view of `pipeline`'s run at `address` (parseViewAddress's forms) and prints
  /// where. Throws std::invalid_argument (a bad address) or view::ViewError (cannot serve).
  ViewSession(const std::string& address, const Pipeline& pipeline);
  /// The watcher and the gate into the engine's options.
  void attach(EngineOptions& options) const;
  /// Its stop button was pressed (the stop it asked is the run's SIGINT stop).
  bool stopped() const { return stopped_.load(); }
  /// Stops serving (open pages see the feed close) and prints what it sent.
  void close();

 private:
  std::shared_ptr<view::ViewWatcher> watcher_;
  std::shared_ptr<FrameGate> gate_;
  std::atomic<bool> stopped_{false};
  std::unique_ptr<view::LiveView> server_;
};

}  // namespace rhecs::app
