#pragma once
// Where a transport stage binds or connects: a ZeroMQ TCP endpoint, checked before any socket.
#include <stdexcept>
#include <string>

namespace rhecs::net {

/// tcp://HOST:PORT: HOST an IPv4 address, a name, or * (every address); PORT 1-65535.
struct Endpoint {
  std::string host;
  int port = 0;
  std::string str() const { return "tcp://" + host + ":" + std::to_string(port); }
  /// 127.x.x.x or localhost: this machine only.
  bool loopback() const { return host.rfind("127.", 0) == 0 || host == "localhost"; }
};

/// Throws std::invalid_argument saying what is valid.
Endpoint parseEndpoint(const std::string& text);

}  // namespace rhecs::net
