// net.publish: every packet its input carries, sent over ZeroMQ (PUB) to the pipelines that
// subscribe (net.subscribe), with its frame number and time: one half of a pipeline split
// across processes or machines. A subscriber too slow to keep up loses packets (at most `queue`
// wait for it here, and as many at its end: ZeroMQ's high-water marks); the graph never waits.
// Across machines the link is CURVE's (curve.hpp): encrypted, and only the subscribers whose
// public keys are in `curve_clients` get in; the others are refused and counted.
#include <zmq.hpp>

#include "curve.hpp"
#include "endpoint.hpp"
#include "packet_codec.hpp"
#include "transport.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::net {

class Publish : public Stage {
 public:
  static StageContract contract() {
    return StageContract("net.publish",
                         "Sink: sends each packet of `in` (of the type `packet` names) with its frame number and time "
                         "over ZeroMQ to the net.subscribe stages connected to `address`; binds 127.0.0.1 unless told "
                         "otherwise. Images raw (sent from the packet, no copy), PNG or JPEG.")
        .inputTypedBy("in", "packet", "the packets to send")
        .param("packet", std::string("features.pixels"), "the packet type carried").choices(codecTypes())
        .param("address", std::string("tcp://127.0.0.1:5560"), "where to bind, tcp://HOST:PORT (127.0.0.1: this machine only)")
        .param("images", std::string("raw"), "how images travel").choices({"raw", "png", "jpeg"})
        .param("jpeg_quality", std::int64_t{90}, "JPEG quality (images: jpeg)").range(1, 100)
        .param("queue", std::int64_t{8}, "packets kept for a slow subscriber; newer ones are dropped for it").range(1, 100000)
        .param("curve_secret_key", std::string(""),
               "CURVE: this publisher's NAME.key_secret file (needed off 127.0.0.1); empty: no CURVE")
        .param("curve_clients", std::string(""), "CURVE: the folder of the NAME.key files of the subscribers let in")
        .evaluation();  // it may carry the simulator's truth to an evaluation stage elsewhere
  }

  explicit Publish(const Config& c)
      : endpoint_(parseEndpoint(c.param<std::string>("address"))), socket_(context_, zmq::socket_type::pub) {
    const std::string secret = c.param<std::string>("curve_secret_key"), clients = c.param<std::string>("curve_clients");
    if (secret.empty() && !endpoint_.loopback())
      throw std::runtime_error("address " + endpoint_.str() +
                               " is not this machine's only (127.0.0.1): across machines the link needs CURVE keys "
                               "(curve_secret_key and curve_clients; rhecs keys create NAME makes a pair)");
    if (secret.empty() != clients.empty())
      throw std::runtime_error("CURVE needs both curve_secret_key (this publisher's) and curve_clients (the subscribers' keys)");
    if (!secret.empty()) {
      zap_ = std::make_unique<ZapAuthenticator>(context_, readAllowedKeys(clients));  // before the bind: it answers its handshakes
      makeCurveServer(socket_, readSecretKeyFile(secret));
    }
    options_.images = imageEncodingFrom(c.param<std::string>("images"));
    options_.jpeg_quality = static_cast<int>(c.param<std::int64_t>("jpeg_quality"));
    socket_.set(zmq::sockopt::sndhwm, static_cast<int>(c.param<std::int64_t>("queue")));
    socket_.set(zmq::sockopt::linger, 0);
    try {
      socket_.bind(endpoint_.str());
    } catch (const zmq::error_t& e) {
      throw std::runtime_error("cannot bind " + endpoint_.str() + ": " + e.what());
    }
  }

  void process(Frame& f) override {
    sendEncoded(socket_, encode({f.index(), f.time_s(), *f.packet("in"), unixNowNs()}, options_));
    ++sent_;
  }

  Metrics summary() const override {
    Metrics m{{"sent", static_cast<double>(sent_)}};
    if (zap_) m.push_back({"handshakes_allowed", static_cast<double>(zap_->allowed())}),
          m.push_back({"handshakes_refused", static_cast<double>(zap_->refused())});
    return m;
  }

 private:
  Endpoint endpoint_;
  EncodeOptions options_;
  zmq::context_t context_{1};
  std::unique_ptr<ZapAuthenticator> zap_;  // CURVE: who may subscribe (its socket closes before the context)
  zmq::socket_t socket_;
  std::uint64_t sent_ = 0;
};

RHECS_REGISTER_STAGE(Publish);

}  // namespace rhecs::net

RHECS_PLUGIN(net) {}
