#include "view_command.hpp"

#include <csignal>
#include <iostream>

#include "rhecs/engine/interrupt.hpp"

namespace rhecs::app {

ViewSession::ViewSession(const std::string& address, const Pipeline& pipeline)
    : watcher_(std::make_shared<view::ViewWatcher>()), gate_(std::make_shared<FrameGate>()) {
  const view::ViewAddress at = view::parseViewAddress(address);
  // The same stop as Ctrl-C's, once: a second press, or a second page, is not a second Ctrl-C.
  view::ViewControls controls{gate_, [this] {
                                if (!stopped_.exchange(true)) InterruptGuard::request(SIGINT);
                              }};
  const view::ViewedRun run{pipeline.name, pipeline.run.clock != ClockKind::Simulated};
  server_ = std::make_unique<view::LiveView>(watcher_, std::move(controls), at, run);
  std::cerr << "rhecs: live view at " << server_->url()
            << (at.loopback() ? "" : " (on this address every request needs its token)") << std::endl;
}

void ViewSession::attach(EngineOptions& options) const {
  options.watcher = watcher_;
  options.gate = gate_;
}

void ViewSession::close() {
  if (!server_) return;
  const view::LiveView::Sent sent = server_->sent();
  server_.reset();
  std::cerr << "rhecs: live view: " << sent.updates << " updates with images";
  if (sent.seconds > 0) std::cerr << " in " << sent.seconds << " s (" << static_cast<double>(sent.updates - 1) / sent.seconds << "/s)";
  std::cerr << ", of " << watcher_->framesDone() << " frames\n";
}

}  // namespace rhecs::app
