// net.subscribe: the packets a net.publish sends, as this pipeline's source: the other half of a
// pipeline split across processes or machines. Each frame is the next packet that arrives (at
// most `queue` wait here while the pipeline is busy; newer ones are lost for it, and counted as a
// gap when the next one comes), with
// the publisher's frame number and time; frames it never got (a gap) are counted, and so is a
// publisher that started again (its frames from 0 anew). A message that is not a packet of the
// port's type is counted and dropped with a warning, never a crash. ZeroMQ reconnects by itself
// when the publisher comes back.
#include <cerrno>
#include <cstring>
#include <chrono>
#include <zmq.hpp>

#include "curve.hpp"
#include "endpoint.hpp"
#include "packet_codec.hpp"
#include "transport.hpp"
#include "rhecs/engine/stats.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::net {

class Subscribe : public Stage {
 public:
  static StageContract contract() {
    return StageContract("net.subscribe",
                         "Source: the packets a net.publish at `address` sends, one a frame, with the publisher's "
                         "frame number and time; counts the frames missed (gaps), the publisher's restarts and the "
                         "messages refused (not a packet of this type).")
        .outputTypedBy("out", "packet", "the packet")
        .output<std::int64_t>("frame", "the publisher's frame number")
        .output<double>("time_s", "the publisher's frame time")
        .param("packet", std::string("features.pixels"), "the packet type carried").choices(codecTypes())
        .param("address", std::string("tcp://127.0.0.1:5560"), "the publisher, tcp://HOST:PORT")
        .param("timeout_s", 5.0, "no packet for this long: the run fails, or ends (on_timeout)").range(0.01, 3600).unit("s")
        .param("on_timeout", std::string("fail"), "fail: the publisher is lost; end: its run is over").choices({"fail", "end"})
        .param("queue", std::int64_t{8}, "packets kept here while this pipeline is busy; newer ones are lost for it").range(1, 100000)
        .param("curve_secret_key", std::string(""), "CURVE: this subscriber's NAME.key_secret file; empty: no CURVE")
        .param("curve_server_key", std::string(""), "CURVE: the publisher's NAME.key file")
        .evaluation();  // it may carry the simulator's truth to an evaluation stage
  }

  explicit Subscribe(const Config& c)
      : type_(c.param<std::string>("packet")), endpoint_(parseEndpoint(c.param<std::string>("address"))),
        timeout_s_(c.param<double>("timeout_s")), end_on_timeout_(c.param<std::string>("on_timeout") == "end"),
        socket_(context_, zmq::socket_type::sub), monitor_(context_, zmq::socket_type::pair) {
    const std::string secret = c.param<std::string>("curve_secret_key"), server = c.param<std::string>("curve_server_key");
    if (secret.empty() != server.empty())
      throw std::runtime_error("CURVE needs both curve_secret_key (this subscriber's) and curve_server_key (the publisher's NAME.key)");
    if (secret.empty() && !endpoint_.loopback())
      throw std::runtime_error("address " + endpoint_.str() + " is not this machine (127.0.0.1): across machines the link needs "
                               "CURVE keys (curve_secret_key and curve_server_key; rhecs keys create NAME makes a pair)");
    if (!secret.empty()) makeCurveClient(socket_, readSecretKeyFile(secret), readPublicKeyFile(server)), curve_ = true;
    watchHandshakes();
    socket_.set(zmq::sockopt::subscribe, "");
    socket_.set(zmq::sockopt::linger, 0);
    // ZeroMQ's default keeps 1000 messages: a busy pipeline would be served frames seconds old.
    socket_.set(zmq::sockopt::rcvhwm, static_cast<int>(c.param<std::int64_t>("queue")));
    socket_.connect(endpoint_.str());  // no peer needed yet: ZeroMQ connects when it is there
  }

  void process(Frame& f) override {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s_);
    for (;;) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - std::chrono::steady_clock::now());
      zmq::pollitem_t items[] = {{socket_.handle(), 0, ZMQ_POLLIN, 0}, {monitor_.handle(), 0, ZMQ_POLLIN, 0}};
      if (left.count() <= 0) return timedOut(f);
      try {
        if (zmq::poll(items, 2, left) == 0) return timedOut(f);
      } catch (const zmq::error_t& e) {
        if (e.num() == EINTR) continue;  // a signal (Ctrl-C) came to this thread: the engine sees the stop
        throw;
      }
      if (items[1].revents & ZMQ_POLLIN) handshakeFailed(f);
      if (!(items[0].revents & ZMQ_POLLIN)) continue;
      if (std::optional<Stamped> s = receive(f)) return emit(f, *s);
    }
  }

  Metrics summary() const override {
    return {{"received", static_cast<double>(received_)}, {"gaps", static_cast<double>(gaps_)},
            {"frames_missed", static_cast<double>(missed_)}, {"restarts", static_cast<double>(restarts_)},
            {"refused", static_cast<double>(refused_)}, {"handshake_failures", static_cast<double>(handshake_failures_)},
            {"transit_ms_p50", transit_us_.quantile(0.5) * 1e-3},
            {"transit_ms_p99", transit_us_.quantile(0.99) * 1e-3}, {"transit_ms_max", transit_us_.quantile(1.0) * 1e-3}};
  }

 private:
  /// One whole message (a header and its bodies); none when it is not a packet of the type.
  std::optional<Stamped> receive(Frame& f) {
    const std::vector<zmq::message_t> parts = receiveMessage(socket_);
    try {
      return decodeMessage(parts, type_);
    } catch (const std::exception& e) {  // a CodecError, or a message too large to hold
      if (++refused_ <= 10) f.log().warn("dropped a message from " + endpoint_.str() + ": " + e.what());
      return std::nullopt;
    }
  }

  void emit(Frame& f, const Stamped& s) {
    if (last_ && s.frame > *last_ + 1) ++gaps_, missed_ += s.frame - *last_ - 1;
    if (last_ && s.frame <= *last_) {
      ++restarts_;
      f.log().info("the publisher at " + endpoint_.str() + " started again (its frame " + std::to_string(s.frame) + " after " +
                   std::to_string(*last_) + ")");
    }
    last_ = s.frame, ++received_;
    if (s.sent_unix_ns > 0) transit_us_.add(static_cast<double>(unixNowNs() - s.sent_unix_ns) * 1e-3);
    f.outPacket("out", s.packet);
    f.out("frame", static_cast<std::int64_t>(s.frame));
    f.out("time_s", s.time_s);
  }

  /// ZeroMQ tells `monitor_` of every handshake that fails. A key refused (AUTH), or a peer that
  /// speaks another mechanism (PROTOCOL), is the pipelines' keys, not the network: the run fails.
  /// One without detail (a peer reset or gone mid-handshake, a wrong server key) is counted, and
  /// ZeroMQ tries again.
  void watchHandshakes() {
    const std::string at = "inproc://rhecs-net-subscribe-" + std::to_string(reinterpret_cast<std::uintptr_t>(this));
    zmq_socket_monitor(socket_.handle(), at.c_str(),
                       ZMQ_EVENT_HANDSHAKE_FAILED_AUTH | ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL | ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL);
    monitor_.set(zmq::sockopt::linger, 0);
    monitor_.connect(at);
  }

  void handshakeFailed(Frame& f) {
    zmq::message_t event, where;
    (void)monitor_.recv(event, zmq::recv_flags::none);  // 2 bytes of the event, 4 of its value
    if (event.more()) (void)monitor_.recv(where, zmq::recv_flags::none);
    std::uint16_t id = 0;
    std::uint32_t value = 0;
    if (event.size() >= 6) std::memcpy(&id, event.data(), 2), std::memcpy(&value, static_cast<const char*>(event.data()) + 2, 4);
    if (id == ZMQ_EVENT_HANDSHAKE_FAILED_AUTH)
      throw std::runtime_error("the publisher at " + endpoint_.str() + " refused this subscriber's CURVE key (ZAP status " +
                               std::to_string(value) + "): its NAME.key must be in the publisher's curve_clients folder");
    if (id == ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL)
      throw std::runtime_error("the handshake with the publisher at " + endpoint_.str() + " failed (ZMTP protocol error " +
                               std::to_string(value) + "): " + (curve_ ? "it does not use CURVE" : "it uses CURVE, this subscriber not") +
                               ", or it is not a net.publish");
    if (++handshake_failures_ <= 3)
      f.log().warn("a handshake with the publisher at " + endpoint_.str() + " failed" +
                   (curve_ ? " (is curve_server_key the publisher's key?)" : "") + "; ZeroMQ tries again");
  }

  void timedOut(Frame& f) {
    if (end_on_timeout_) return f.endOfStream();
    throw std::runtime_error("no packet from " + endpoint_.str() + " for " + formatted("%g", timeout_s_) + " s (timeout_s)" +
                             (handshake_failures_ ? "; " + std::to_string(handshake_failures_) + " handshakes with it failed" +
                                                        (curve_ ? " (is curve_server_key the publisher's key?)" : "")
                                                  : std::string()));
  }

  std::string type_;
  Endpoint endpoint_;
  double timeout_s_;
  bool end_on_timeout_;
  zmq::context_t context_{1};
  zmq::socket_t socket_, monitor_;
  std::optional<std::uint64_t> last_;
  bool curve_ = false;
  std::uint64_t received_ = 0, gaps_ = 0, missed_ = 0, restarts_ = 0, refused_ = 0, handshake_failures_ = 0;
  LatencyHistogram transit_us_;  // send to emit, by the two machines' clocks (fixed memory however long the run)
};

RHECS_REGISTER_STAGE(Subscribe);

}  // namespace rhecs::net
