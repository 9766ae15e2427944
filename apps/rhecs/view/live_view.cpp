#include "live_view.hpp"

#include <civetweb.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <random>
#include <regex>

#include "image_mat.hpp"

namespace rhecs::app::view {

extern const char* const kPage;  // page.html, built in (page.cpp.in)

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

bool ViewAddress::loopback() const { return host.rfind("127.", 0) == 0; }

ViewAddress parseViewAddress(const std::string& text) {
  ViewAddress a;
  if (text.empty()) return a;
  static const std::regex form(R"(^(?:((?:\d{1,3}\.){3}\d{1,3}|localhost)?:)?(\d{1,5})$)");
  std::smatch m;
  const bool ok = std::regex_match(text, m, form);
  const int port = ok ? std::stoi(m[2].str()) : -1;
  if (!ok || port > 65535)
    throw std::invalid_argument("--view '" + text + "': give ADDR:PORT, :PORT or PORT (an IPv4 address, port 0-65535; 0: a free one)" +
                                (text.find(".yaml") != std::string::npos ? "; put the pipeline FILE before --view" : ""));
  if (m[1].matched && m[1].str() != "localhost") a.host = m[1].str();
  a.port = port;
  return a;
}

namespace {

/// 128 random bits, hex.
std::string newToken() {
  std::random_device random;
  std::string t;
  for (int i = 0; i < 4; ++i) {
    char part[9];
    std::snprintf(part, sizeof part, "%08x", random());
    t += part;
  }
  return t;
}

/// Equal, in a time that does not tell how much of it matched.
bool sameToken(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

json point(const Eigen::Vector2d& p) { return json::array({p.x(), p.y()}); }

json marks(const std::vector<Mark>& ms) {
  json out = json::array();
  for (const Mark& m : ms)
    out.push_back({{"name", m.name}, {"at", {point(m.at_px[0]), point(m.at_px[1])}}, {"valid", {m.valid[0], m.valid[1]}}});
  return out;
}

json pixelPair(const Eigen::Vector4d& px) { return json::array({json::array({px[0], px[1]}), json::array({px[2], px[3]})}); }

json taskOf(const FrameView& f) {
  json t = json::object();
  if (f.target) {
    t["phase"] = std::string(toString(f.target->phase));
    t["id"] = f.target->id;
    t["feature"] = f.target->feature;
    if (f.target->image_px) t["image_px"] = pixelPair(*f.target->image_px);
  }
  if (f.status) {
    if (std::isfinite(f.status->error_px)) t["error_px"] = f.status->error_px;
    t["arrived"] = f.status->arrived;
    if (f.status->goal_px) t["goal_px"] = pixelPair(*f.status->goal_px);
    if (!f.status->failure.empty()) t["failure"] = f.status->failure;
  }
  return t;
}

json seriesJson(const std::vector<Series>& all) {
  json out = json::array();
  for (const Series& s : all) {
    json points = json::array();
    for (const SeriesPoint& p : s.points) points.push_back({p.frame, p.time_s, p.value});
    out.push_back({{"name", s.name}, {"unit", s.unit}, {"points", std::move(points)}});
  }
  return out;
}

json stagesJson(const std::vector<StageTimes>& all) {
  json out = json::array();
  for (const StageTimes& s : all)
    out.push_back({{"name", s.name}, {"frames", s.frames}, {"last_us", s.last_us}, {"mean_us", s.us.mean},
                   {"p50_us", s.us.p50}, {"p99_us", s.us.p99}, {"max_us", s.us.max}});
  return out;
}

/// The views an image port gave: a stereo pair's two, or one image.
std::vector<const Image*> viewsOf(const Packet& p) {
  if (p.empty()) return {};
  if (p.typeName() == PacketTraits<StereoImages>::name) {
    const StereoImages& s = p.get<StereoImages>();
    return {&s.view[0], &s.view[1]};
  }
  return {&p.get<Image>()};
}

std::string header(mg_connection* conn, const char* name) {
  const char* v = mg_get_header(conn, name);
  return v ? v : "";
}

}  // namespace

/// The handlers' state: what they read (the watcher), steer (the controls), and count.
struct LiveView::Impl {
  std::shared_ptr<const ViewWatcher> watcher;
  ViewControls controls;
  ViewedRun run;
  std::string token;
  int port = 0;
  std::atomic<int> feeds{0};  // pages connected: each holds one of the server's threads
  static constexpr int kMaxFeeds = 6;

  /// The JPEGs of one frame's image port, shared by the pages that show it.
  struct Encoded {
    std::uint64_t frame = 0;
    std::size_t port = 0;
    std::vector<std::vector<unsigned char>> jpegs;
    std::vector<std::pair<int, int>> sizes;
  };
  std::mutex encoded_mutex;
  std::shared_ptr<const Encoded> encoded;

  mutable std::mutex sent_mutex;
  Sent sent;
  std::optional<Clock::time_point> first_sent;

  /// One page's feed: what it has already been sent.
  struct Feed {
    std::optional<std::uint64_t> images_frame, series_after;
    std::size_t image_port = 0;
  };

  std::shared_ptr<const Encoded> encode(const FrameView& f, std::size_t port) {
    std::lock_guard lock(encoded_mutex);
    if (encoded && encoded->frame == f.index && encoded->port == port) return encoded;
    auto e = std::make_shared<Encoded>();
    e->frame = f.index, e->port = port;
    if (port < f.images.size())
      for (const Image* im : viewsOf(f.images[port])) {
        std::vector<unsigned char> jpeg;
        try {
          if (!cv::imencode(".jpg", asMat(*im), jpeg, {cv::IMWRITE_JPEG_QUALITY, 80})) continue;
        } catch (const cv::Exception&) {  // an empty or odd image: that view is not shown
          continue;
        }
        e->jpegs.push_back(std::move(jpeg));
        e->sizes.emplace_back(im->width, im->height);
      }
    encoded = e;
    return e;
  }

  json state(const FrameView* f) const {
    json s = {{"title", run.title}, {"paced", run.paced}, {"frames_done", watcher->framesDone()}, {"paused", controls.gate->paused()},
              {"image_ports", watcher->imagePorts()}, {"stages", stagesJson(watcher->stageTimes())}};
    if (!f) return s;
    s["frame"] = f->index, s["time_s"] = f->time_s;
    s["features"] = marks(f->features), s["truth"] = marks(f->truth), s["task"] = taskOf(*f);
    return s;
  }

  /// The feed's next message: the newest frame's figures, the series points it has not had, and
  /// the JPEGs when the frame is new to it: [u32 JSON length][JSON]([u32 JPEG length][JPEG])…
  std::string update(Feed& feed) {
    const auto frame = watcher->waitNewer(feed.images_frame, std::chrono::milliseconds(250));
    json s = state(frame.get());
    std::shared_ptr<const Encoded> images;
    if (frame && frame->index != feed.images_frame) {
      images = encode(*frame, feed.image_port);
      feed.images_frame = frame->index;
      json views = json::array();
      for (const auto& [w, h] : images->sizes) views.push_back({{"width", w}, {"height", h}});
      s["views"] = views, s["image_port"] = feed.image_port;
      countSent();
    }
    const std::vector<Series> series = watcher->seriesAfter(feed.series_after, 5000);
    for (const Series& sr : series)
      if (!sr.points.empty()) feed.series_after = std::max(feed.series_after.value_or(0), sr.points.back().frame);
    s["series"] = seriesJson(series);
    s["view_updates"] = sentNow().updates;
    std::string out;
    auto append = [&](const void* data, std::size_t n) {
      const std::uint32_t len = static_cast<std::uint32_t>(n);
      const unsigned char le[4] = {static_cast<unsigned char>(len), static_cast<unsigned char>(len >> 8),
                                   static_cast<unsigned char>(len >> 16), static_cast<unsigned char>(len >> 24)};
      out.append(reinterpret_cast<const char*>(le), 4).append(static_cast<const char*>(data), n);
    };
    const std::string text = s.dump(-1, ' ', false, json::error_handler_t::replace);
    append(text.data(), text.size());
    if (images)
      for (const auto& j : images->jpegs) append(j.data(), j.size());
    return out;
  }

  void countSent() {
    std::lock_guard lock(sent_mutex);
    const auto now = Clock::now();
    if (!first_sent) first_sent = now;
    ++sent.updates, sent.seconds = std::chrono::duration<double>(now - *first_sent).count();
  }
  Sent sentNow() const {
    std::lock_guard lock(sent_mutex);
    return sent;
  }

  // Who may come in.
  bool tokenOk(mg_connection* conn) const {
    if (token.empty()) return true;
    const mg_request_info* ri = mg_get_request_info(conn);
    std::string given = header(conn, "X-Rhecs-Token");
    if (given.empty() && ri->query_string) {
      char buf[128];
      if (mg_get_var(ri->query_string, std::strlen(ri->query_string), "token", buf, sizeof buf) > 0) given = buf;
    }
    return sameToken(given, token);
  }
  /// On the loopback address, which needs no token, the Host a browser names must be this
  /// machine's: a page elsewhere whose name is made to resolve to 127.0.0.1 (DNS rebinding)
  /// names its own.
  bool hostOk(mg_connection* conn) const {
    if (!token.empty()) return true;  // the token guards it
    const std::string host = header(conn, "Host"), at = ":" + std::to_string(port);
    if (host.size() <= at.size() || host.compare(host.size() - at.size(), at.size(), at) != 0) return false;
    const std::string name = host.substr(0, host.size() - at.size());
    return name == "localhost" || name.rfind("127.", 0) == 0;
  }
  /// A browser names the page a request comes from (Origin): it must be this server's own.
  static bool sameOrigin(mg_connection* conn) {
    const std::string origin = header(conn, "Origin"), host = header(conn, "Host");
    if (origin.empty()) return true;  // not from a page (curl, a test): the token guards it
    return origin == "http://" + host;
  }
};

namespace {

using Impl = LiveView::Impl;

void reply(mg_connection* conn, const char* type, const std::string& body) {
  mg_send_http_ok(conn, type, static_cast<long long>(body.size()));
  mg_write(conn, body.data(), body.size());
}

bool isUpgrade(mg_connection* conn) { return !header(conn, "Upgrade").empty(); }

int refuse(mg_connection* conn, int status, const std::string& why) {
  if (!isUpgrade(conn)) return mg_send_http_error(conn, status, "%s", why.c_str()), status;
  // civetweb's error reply to a WebSocket handshake leaves out the status line: written here.
  mg_printf(conn, "HTTP/1.1 %d %s\r\nContent-Type: text/plain\r\nContent-Length: %zu\r\nConnection: close\r\n\r\n%s", status,
            mg_get_response_code_text(conn, status), why.size(), why.c_str());
  return status;
}

/// Before every request: the token (off the loopback address), and a feed only for this
/// server's own page.
int authorize(mg_connection* conn, void* data) {
  const Impl& v = *static_cast<const Impl*>(data);
  if (!v.tokenOk(conn))
    return refuse(conn, 403, "rhecs live view: this address needs the token printed when the run started (?token=...)\n"), 0;
  if (!v.hostOk(conn)) return refuse(conn, 403, "rhecs live view: open it as 127.0.0.1 or localhost\n"), 0;
  if (isUpgrade(conn) && !Impl::sameOrigin(conn))
    return refuse(conn, 403, "rhecs live view: the feed is for this server's own page\n"), 0;
  if (isUpgrade(conn) && v.feeds.load() >= Impl::kMaxFeeds)  // the controls must still find a thread
    return refuse(conn, 503, "rhecs live view: " + std::to_string(Impl::kMaxFeeds) + " pages are open already\n"), 0;
  return 1;
}

int onPage(mg_connection* conn, void* data) {
  const Impl& v = *static_cast<const Impl*>(data);
  const std::string uri = mg_get_request_info(conn)->local_uri;
  if (uri != "/") return refuse(conn, 404, "rhecs live view: no " + uri + " (the page is /)\n");
  std::string page = kPage;
  const std::string at = "<title>";
  std::string title;  // the pipeline's name is any text: escaped
  for (const char ch : v.run.title)
    title += ch == '<' ? "&lt;" : ch == '>' ? "&gt;" : ch == '&' ? "&amp;" : std::string(1, ch);
  if (auto p = page.find(at); p != std::string::npos) page.insert(p + at.size(), title + " · ");
  mg_response_header_start(conn, 200);
  mg_response_header_add(conn, "Content-Type", "text/html; charset=utf-8", -1);
  mg_response_header_add(conn, "Cache-Control", "no-store", -1);
  mg_response_header_add(conn, "Content-Length", std::to_string(page.size()).c_str(), -1);
  mg_response_header_send(conn);
  mg_write(conn, page.data(), page.size());
  return 200;
}

int onState(mg_connection* conn, void* data) {
  const Impl& v = *static_cast<const Impl*>(data);
  try {
    const auto frame = v.watcher->latest();
    json s = v.state(frame.get());
    s["view_updates"] = v.sentNow().updates;
    reply(conn, "application/json", s.dump(-1, ' ', false, json::error_handler_t::replace));
    return 200;
  } catch (const std::exception& e) {  // nothing may leave a C callback
    return refuse(conn, 500, std::string("rhecs live view: ") + e.what() + "\n");
  }
}

int onControl(mg_connection* conn, void* data) {
  Impl& v = *static_cast<Impl*>(data);
  const mg_request_info* ri = mg_get_request_info(conn);
  if (std::strcmp(ri->request_method, "POST") != 0) return refuse(conn, 405, "rhecs live view: controls are POST requests\n");
  if (header(conn, "X-Rhecs-Control").empty() || !Impl::sameOrigin(conn))
    return refuse(conn, 403, "rhecs live view: a control needs the header X-Rhecs-Control, from this server's page\n");
  const std::string action = std::string(ri->local_uri).substr(std::strlen("/control/"));
  FrameGate& gate = *v.controls.gate;
  if (action == "pause") gate.pause();
  else if (action == "resume") gate.resume();
  else if (action == "step") gate.pause(), gate.step();
  else if (action == "stop") v.controls.stop();
  else return refuse(conn, 404, "rhecs live view: no control '" + action + "' (pause, resume, step, stop)\n");
  reply(conn, "application/json", json{{"paused", gate.paused()}, {"action", action}}.dump());
  return 200;
}

void onFeedReady(mg_connection* conn, void* data) {
  ++static_cast<Impl*>(data)->feeds;
  mg_set_user_connection_data(conn, new Impl::Feed);
}

int onFeedData(mg_connection* conn, int flags, char* text, std::size_t size, void* data) {
  Impl& v = *static_cast<Impl*>(data);
  const int opcode = flags & 0xf;
  if (opcode == MG_WEBSOCKET_OPCODE_CONNECTION_CLOSE) return 0;
  if (opcode != MG_WEBSOCKET_OPCODE_TEXT) return 1;
  auto* feed = static_cast<Impl::Feed*>(mg_get_user_connection_data(conn));
  if (!feed) return 0;
  // {"images": K}: the image port to show (a page that changes it gets its images anew).
  const json ask = json::parse(std::string(text, size), nullptr, false);
  if (ask.is_object() && ask.contains("images") && ask["images"].is_number_unsigned()) {
    const std::size_t port = ask["images"].get<std::size_t>();
    if (port != feed->image_port) feed->image_port = port, feed->images_frame.reset();
  }
  try {
    const std::string message = v.update(*feed);
    return mg_websocket_write(conn, MG_WEBSOCKET_OPCODE_BINARY, message.data(), message.size()) > 0 ? 1 : 0;
  } catch (const std::exception&) {  // nothing may leave a C callback: the page's feed closes instead
    return 0;
  }
}

void onFeedClose(const mg_connection* conn, void* data) {
  auto* feed = static_cast<Impl::Feed*>(mg_get_user_connection_data(conn));
  if (feed) --static_cast<Impl*>(data)->feeds;
  delete feed;
}

}  // namespace

LiveView::LiveView(std::shared_ptr<const ViewWatcher> watcher, ViewControls controls, const ViewAddress& address, ViewedRun run)
    : impl_(std::make_unique<Impl>()), host_(address.host) {
  impl_->watcher = std::move(watcher), impl_->controls = std::move(controls), impl_->run = std::move(run);
  if (!address.loopback()) impl_->token = token_ = newToken();
  mg_init_library(MG_FEATURES_WEBSOCKET);
  const std::string ports = address.host + ":" + std::to_string(address.port);
  // A page holds a thread while it is open (civetweb): at most kMaxFeeds, the rest for requests.
  // A page asks for an update at least every 250 ms; one silent for 30 s is gone.
  const char* options[] = {"listening_ports", ports.c_str(), "num_threads", "12", "enable_directory_listing", "no",
                           "websocket_timeout_ms", "30000", "tcp_nodelay", "1", nullptr};
  // tcp_nodelay: civetweb writes a WebSocket frame's header and payload apart, and with Nagle's
  // algorithm the second waited for the page's delayed ACK: 44 ms an update (22/s) at 30 frames/s.
  mg_callbacks callbacks{};
  mg_init_data init{&callbacks, impl_.get(), options};
  char why[256] = "";
  unsigned code = 0;
  mg_error_data error{&code, why, sizeof why};
  server_ = mg_start2(&init, &error);
  if (!server_) {
    mg_exit_library();
    throw ViewError("cannot serve the live view on " + ports + ": " + (why[0] ? why : "the server did not start") +
                    " (is the port in use, or the address not this machine's?)");
  }
  mg_server_port bound[1];
  port_ = mg_get_server_ports(server_, 1, bound) == 1 ? bound[0].port : address.port;
  impl_->port = port_;
  void* d = impl_.get();
  mg_set_auth_handler(server_, "/", authorize, d);
  mg_set_request_handler(server_, "/state", onState, d);
  mg_set_request_handler(server_, "/control/", onControl, d);
  mg_set_websocket_handler(server_, "/ws", nullptr, onFeedReady, onFeedData, onFeedClose, d);
  mg_set_request_handler(server_, "/", onPage, d);
}

LiveView::~LiveView() {
  mg_stop(server_);
  mg_exit_library();
}

std::string LiveView::url() const {
  return "http://" + host_ + ":" + std::to_string(port_) + "/" + (token_.empty() ? "" : "?token=" + token_);
}

LiveView::Sent LiveView::sent() const { return impl_->sentNow(); }

}  // namespace rhecs::app::view
