#pragma once
// LiveView: a web page served from the running process (civetweb, Debian's libcivetweb-dev),
// showing what a ViewWatcher gathers, with pause, step and stop.
//
//   GET  /                 the page (page.html, built in)
//   GET  /state            the newest frame's figures as JSON (no images)
//   WS   /ws               the page's feed: it asks for an update when it has drawn the last, so
//                          that updates come at most at the display's rate and a slow page gets
//                          fewer; each reply is one binary message, the JSON then the JPEGs
//   POST /control/ACTION   pause, resume, step or stop (stop: the same safe stop as Ctrl-C)
//
// On 127.0.0.1 (the default) anyone on this machine may watch and steer, as with any local tool.
// On any other address every request and the WebSocket need the token printed at start (as
// ?token= or the header X-Rhecs-Token): without it, 403. The controls also need the header
// X-Rhecs-Control and a WebSocket or control from another site's page (its Origin not this
// server) gets 403, so that a web page the user visits cannot steer the run.
#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>

#include "rhecs/engine/frame_gate.hpp"
#include "view_watcher.hpp"

struct mg_context;
struct mg_connection;

namespace rhecs::app::view {

struct ViewAddress {
  std::string host = "127.0.0.1";
  int port = 0;  ///< 0: a free one
  bool loopback() const;
};
/// "ADDR:PORT", ":PORT" or "PORT" (IPv4; "localhost" is 127.0.0.1), "" the default 127.0.0.1 and
/// a free port. Throws std::invalid_argument saying what is valid.
ViewAddress parseViewAddress(const std::string& text);

struct ViewControls {
  std::shared_ptr<FrameGate> gate;
  std::function<void()> stop;  ///< the run's safe stop (called from a server thread)
};

/// What the page says of the run: its name, and whether a clock paces it (realtime, or its
/// source's): the page's default cap on its updates is the display's rate for a paced run, whose
/// spare time the browser may have, and 4/s for an unpaced one, which every update slows.
struct ViewedRun {
  std::string title;
  bool paced = false;
};

/// Serving failed (the address is in use, or not this machine's).
class ViewError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class LiveView {
 public:
  LiveView(std::shared_ptr<const ViewWatcher> watcher, ViewControls controls, const ViewAddress& address, ViewedRun run);
  ~LiveView();  ///< stops serving: open pages see the feed close
  LiveView(const LiveView&) = delete;
  LiveView& operator=(const LiveView&) = delete;

  /// Where to open it: http://HOST:PORT/, with ?token=… when one is needed.
  std::string url() const;
  int port() const { return port_; }
  const std::string& token() const { return token_; }  ///< empty on a loopback address
  /// Updates sent to pages with new images, and over how long (s) since the first.
  struct Sent {
    std::uint64_t updates = 0;
    double seconds = 0;
  };
  Sent sent() const;

  struct Impl;  // the handlers' state (live_view.cpp)

 private:
  std::unique_ptr<Impl> impl_;
  mg_context* server_ = nullptr;
  std::string host_, token_;
  int port_ = 0;
};

}  // namespace rhecs::app::view
