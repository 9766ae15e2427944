#pragma once
// A packet as one ZeroMQ multipart message, both ways: what net.publish sends, net.subscribe
// receives, and the benchmark times.
#include <string_view>
#include <vector>
#include <zmq.hpp>

#include "packet_codec.hpp"

namespace rhecs::net {

/// The header, then each body from where it is (no copy: ZeroMQ lets go of the packet's pixels
/// once they are sent).
void sendEncoded(zmq::socket_t& socket, const Encoded& e);
/// The parts of the next whole message (blocks until one is there).
std::vector<zmq::message_t> receiveMessage(zmq::socket_t& socket);
/// The packet a received message holds (see decode).
Stamped decodeMessage(const std::vector<zmq::message_t>& parts, std::string_view expected_type);

}  // namespace rhecs::net
