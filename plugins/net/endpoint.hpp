#pragma once
// Where a transport stage binds or connects: a ZeroMQ TCP endpoint, checked before any socket.
#include <chrono>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace rhecs::net {

/// tcp://HOST:PORT: HOST an IPv4 address, a name, or * (every address); PORT 1-65535.
struct Endpoint {
  std::string host;
  int port = 0;
  std::string str() const { return "tcp://" + host + ":" + std::to_string(port); }
  /// 127.x.x.x: this machine only ("localhost" is not: ZeroMQ binds no names).
  bool loopback() const { return host.rfind("127.", 0) == 0; }
};

/// Throws std::invalid_argument saying what is valid.
Endpoint parseEndpoint(const std::string& text);

/// This machine's wall clock, ns since 1970: a packet's send time, and its transit on arrival.
inline std::int64_t unixNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
}

}  // namespace rhecs::net
