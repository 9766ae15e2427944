#include "transport.hpp"

namespace rhecs::net {

void sendEncoded(zmq::socket_t& socket, const Encoded& e) {
  socket.send(zmq::buffer(e.header), e.bodies.empty() ? zmq::send_flags::none : zmq::send_flags::sndmore);
  for (std::size_t k = 0; k < e.bodies.size(); ++k) {
    auto* keep = new std::shared_ptr<const void>(e.bodies[k].keep);  // ZeroMQ's free callback deletes it
    zmq::message_t body(const_cast<std::uint8_t*>(e.bodies[k].data), e.bodies[k].size,
                        [](void*, void* hint) { delete static_cast<std::shared_ptr<const void>*>(hint); }, keep);
    socket.send(body, k + 1 < e.bodies.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
  }
}

std::vector<zmq::message_t> receiveMessage(zmq::socket_t& socket) {
  std::vector<zmq::message_t> parts;
  do {
    parts.emplace_back();
    (void)socket.recv(parts.back(), zmq::recv_flags::none);
  } while (parts.back().more());
  return parts;
}

Stamped decodeMessage(const std::vector<zmq::message_t>& parts, std::string_view expected_type) {
  std::vector<Body> bodies;
  for (std::size_t k = 1; k < parts.size(); ++k) bodies.push_back({parts[k].data<std::uint8_t>(), parts[k].size(), nullptr});
  return decode(parts.at(0).data<std::uint8_t>(), parts[0].size(), bodies, expected_type);
}

}  // namespace rhecs::net
