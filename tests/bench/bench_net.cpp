// Issue 18: a 640×480 stereo pair through the transport's encoding, a ZeroMQ PUSH/PULL over TCP
// on 127.0.0.1 and the decoding, against a bare ZeroMQ send of the same bytes on the same kind
// of socket, in the same run (the goal: at most 1.5× its time).
//   build/bin/bench_net --benchmark_repetitions=3
#include <benchmark/benchmark.h>

#include <chrono>
#include <zmq.hpp>

#include "packet_codec.hpp"
#include "transport.hpp"
#include "rhecs/domain/types.hpp"

namespace {

rhecs::StereoImages pairOf(int channels) {
  rhecs::StereoImages pair;
  for (int i = 0; i < 2; ++i) {
    pair.view[i] = rhecs::Image(640, 480, channels);
    for (std::size_t k = 0; k < pair.view[i].pixels.size(); ++k) pair.view[i].pixels[k] = static_cast<std::uint8_t>(k * 13 + i);
  }
  return pair;
}

/// A connected PUSH → PULL pair on a free TCP port of 127.0.0.1.
struct Link {
  zmq::context_t context{1};
  zmq::socket_t push{context, zmq::socket_type::push}, pull{context, zmq::socket_type::pull};
  Link() {
    pull.bind("tcp://127.0.0.1:*");
    push.connect(pull.get(zmq::sockopt::last_endpoint));
  }
};

// The bare send: the two views' bytes as two message parts, copied into ZeroMQ's messages as a
// program without our codec would, then received.
void sendRaw(Link& link, const rhecs::StereoImages& pair, std::vector<zmq::message_t>& parts) {
  link.push.send(zmq::buffer(pair.view[0].pixels), zmq::send_flags::sndmore);
  link.push.send(zmq::buffer(pair.view[1].pixels), zmq::send_flags::none);
  parts = rhecs::net::receiveMessage(link.pull);
  benchmark::DoNotOptimize(parts.back().data());
}

// The transport: encode (a header; the pixels sent from the packet itself), send, receive, decode
// into a new StereoImages packet (the pixels copied out of ZeroMQ's messages once).
void sendPacket(Link& link, const rhecs::Packet& packet, std::uint64_t frame, std::vector<zmq::message_t>& parts) {
  rhecs::net::sendEncoded(link.push, rhecs::net::encode({frame, 0.0, packet}));
  parts = rhecs::net::receiveMessage(link.pull);
  const rhecs::net::Stamped s = rhecs::net::decodeMessage(parts, "stereo_images");
  benchmark::DoNotOptimize(s.packet.get<rhecs::StereoImages>().view[1].pixels.data());
}

// Both, one after the other in every iteration on the same link, each timed: TCP on this VM's
// loopback runs in two modes (a pair in 0.17 ms or in 2.2 ms, whichever the socket settles in),
// so only the two on the same socket at the same time compare. Counters: the mean time of each
// (µs) and their ratio.
void TransportAgainstRaw(benchmark::State& state) {
  const rhecs::StereoImages pair = pairOf(static_cast<int>(state.range(0)));
  const rhecs::Packet packet = rhecs::Packet::of(pair);
  Link link;
  std::vector<zmq::message_t> parts;
  std::uint64_t frame = 0;
  double raw_s = 0, transport_s = 0;
  using Clock = std::chrono::steady_clock;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    sendRaw(link, pair, parts);
    const auto t1 = Clock::now();
    sendPacket(link, packet, frame++, parts);
    const auto t2 = Clock::now();
    raw_s += std::chrono::duration<double>(t1 - t0).count(), transport_s += std::chrono::duration<double>(t2 - t1).count();
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["raw_us"] = raw_s / n * 1e6;
  state.counters["transport_us"] = transport_s / n * 1e6;
  state.counters["transport_over_raw"] = transport_s / raw_s;
}

}  // namespace

// Grey (1) and BGR (3) views.
BENCHMARK(TransportAgainstRaw)->Arg(1)->Arg(3)->UseRealTime();
BENCHMARK_MAIN();
