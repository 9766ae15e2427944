#pragma once
// CURVE keys for a link across machines (ZeroMQ's CurveZMQ: encryption and authentication by
// public keys, RFC 26/CURVEZMQ), in the files pyzmq's zmq.auth and CZMQ's zcert write and read:
// NAME.key holds a public key, NAME.key_secret the public and the secret one, each as
//     curve
//         public-key = "40 Z85 characters"
//         secret-key = "40 Z85 characters"
// A publisher (the CURVE server) allows the subscribers whose public keys are the *.key files
// of a folder; every other peer is refused by its ZAP handler (ZeroMQ's authentication protocol,
// RFC 27/ZAP) and counted.
#include <atomic>
#include <cstdint>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <zmq.hpp>

namespace rhecs::net {

/// A key file that cannot be read, or holds no key of the kind asked: says which and why.
struct KeyError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct KeyPair {
  std::string public_z85, secret_z85;
};

/// NAME.key_secret: the pair. Refused when others may read it (its mode allows group or others).
KeyPair readSecretKeyFile(const std::string& path);
/// NAME.key (or a secret file: its public key).
std::string readPublicKeyFile(const std::string& path);
/// The public keys of the *.key files in `folder` (Z85); at least one.
std::set<std::string> readAllowedKeys(const std::string& folder);
/// A new pair: PATH.key and PATH.key_secret (mode 0600), written whole (a temporary, renamed).
KeyPair writeNewKeyPair(const std::string& path);

/// Makes `socket` a CURVE server with `keys` (before it binds).
void makeCurveServer(zmq::socket_t& socket, const KeyPair& keys);
/// Makes `socket` a CURVE client with its own `keys`, trusting the server's public key.
void makeCurveClient(zmq::socket_t& socket, const KeyPair& keys, const std::string& server_public_z85);

/// ZeroMQ's ZAP handler for one context: a thread that answers the context's CURVE handshakes,
/// allowing the public keys given and refusing (and counting) every other. It must exist before
/// a CURVE server socket of the context binds; its destructor ends the thread (it polls every
/// 100 ms), and must run before the context is closed. A peer refused tries again (ZeroMQ
/// reconnects), so the counts are of handshakes, not of peers.
class ZapAuthenticator {
 public:
  ZapAuthenticator(zmq::context_t& context, std::set<std::string> allowed_z85);
  ~ZapAuthenticator();
  ZapAuthenticator(const ZapAuthenticator&) = delete;
  ZapAuthenticator& operator=(const ZapAuthenticator&) = delete;
  std::uint64_t allowed() const { return allowed_.load(); }
  std::uint64_t refused() const { return refused_.load(); }

 private:
  void serve();
  zmq::socket_t socket_;
  std::set<std::string> keys_;
  std::atomic<std::uint64_t> allowed_{0}, refused_{0};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace rhecs::net
