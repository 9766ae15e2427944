// The transport stages (net.publish → net.subscribe over ZeroMQ on 127.0.0.1): two pipelines in
// one process, and a bare ZeroMQ socket that sends what a real peer would not.
#include <gtest/gtest.h>

#include <future>
#include <map>
#include <mutex>
#include <thread>
#include <zmq.hpp>

#include "../unit/helpers.hpp"
#include "packet_codec.hpp"
#include "rhecs/engine/engine.hpp"
#include "rhecs/domain/types.hpp"

using rhecs::RunResult;
using rhecs::RunStatus;

namespace {

/// What the subscriber gave on each of its frames: its `out` and `frame` outputs.
struct Received : rhecs::RunWatcher {
  std::mutex mutex;
  std::map<std::string, std::size_t> port_of;  // "stage.port" → the watcher's number
  std::vector<std::string> names;
  std::map<std::uint64_t, std::map<std::string, rhecs::Packet>> frames;
  bool watches(const Port& p) override {
    if (p.stage != "recv") return false;
    names.push_back(std::string(p.port));
    return true;
  }
  void output(std::size_t port, std::uint64_t frame, double, const rhecs::Packet& packet) override {
    std::lock_guard lock(mutex);
    frames[frame][names.at(port)] = packet;
  }
  void frameDone(std::uint64_t) override {}
};

std::future<RunResult> runAsync(const std::string& yaml, std::shared_ptr<rhecs::RunWatcher> watcher = nullptr) {
  auto l = rhecs::test::loadText(yaml);
  EXPECT_TRUE(l.ok()) << rhecs::test::allErrors(l);
  auto pipeline = std::make_shared<rhecs::Pipeline>(std::move(*l.pipeline));
  return std::async(std::launch::async, [pipeline, watcher] {
    rhecs::EngineOptions options;
    options.watcher = watcher;
    rhecs::Engine engine(*pipeline, options);
    return engine.run();
  });
}

double metric(const RunResult& r, const std::string& stage, const std::string& name) {
  for (const auto& s : r.stats.stages)
    if (s.name == stage)
      for (const auto& [k, v] : s.summary)
        if (k == name) return v;
  ADD_FAILURE() << "no " << stage << "." << name;
  return -1;
}

/// Queues of 1000 at both ends: on a loaded machine the subscriber's pipeline may fall behind
/// for a while, and these tests are about what arrives, not what a short queue loses.
std::string subscriber(int port, const std::string& packet = "int", double timeout_s = 1.5) {
  return "stages:\n  recv: { type: net.subscribe, params: { packet: " + packet + ", address: \"tcp://127.0.0.1:" +
         std::to_string(port) + "\", timeout_s: " + std::to_string(timeout_s) + ", on_timeout: end, queue: 1000 } }\n" +
         "  sink: { type: test.sink, in: { in: recv.frame } }\nrun: { frames: 0, clock: source }\n";
}

std::string publisher(int port, int frames, const std::string& clock = "realtime") {
  return "stages:\n  src:  { type: test.source }\n  send: { type: net.publish, in: { in: src.value }, params: { packet: int, queue: 1000, "
         "address: \"tcp://127.0.0.1:" + std::to_string(port) + "\" } }\nrun: { frames: " + std::to_string(frames) +
         ", clock: " + clock + ", rate_hz: 200 }\n";
}

/// A bare PUB socket at the port, given time for the subscriber to join.
struct BarePeer {
  zmq::context_t context{1};
  zmq::socket_t socket{context, zmq::socket_type::pub};
  explicit BarePeer(int port) {
    socket.set(zmq::sockopt::linger, 0);
    socket.bind("tcp://127.0.0.1:" + std::to_string(port));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the subscriber connects and subscribes
  }
  void send(const std::vector<std::string>& parts) {
    for (std::size_t k = 0; k < parts.size(); ++k)
      socket.send(zmq::buffer(parts[k]), k + 1 < parts.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
  }
  void sendPacket(std::uint64_t frame, const rhecs::Packet& p) {
    const rhecs::net::Encoded e = rhecs::net::encode({frame, 0.005 * static_cast<double>(frame), p});
    std::vector<std::string> parts{std::string(e.header.begin(), e.header.end())};
    for (const auto& b : e.bodies) parts.emplace_back(reinterpret_cast<const char*>(b.data), b.size);
    send(parts);
  }
};

}  // namespace

TEST(NetTransport, EveryPacketArrivesWithItsFrameNumberAndTimeInOrder) {
  auto received = std::make_shared<Received>();
  auto sub = runAsync(subscriber(5611), received);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const RunResult pub = runAsync(publisher(5611, 300)).get();
  ASSERT_EQ(pub.status, RunStatus::Completed) << pub.error;
  const RunResult r = sub.get();
  ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
  // PUB/SUB: the first packets may be sent before the subscription reaches the publisher. The
  // publisher's realtime clock may drop a tick on a loaded machine: its frame numbers then skip
  // one, which the subscriber counts as a gap. Nothing else may be missing.
  const auto dropped = static_cast<double>(pub.stats.dropped_frames);
  const double got = metric(r, "recv", "received");
  EXPECT_GE(got, 250) << "of 300";
  EXPECT_LE(metric(r, "recv", "gaps"), dropped);
  EXPECT_LE(metric(r, "recv", "frames_missed"), dropped);
  EXPECT_EQ(metric(r, "recv", "refused"), 0);
  std::lock_guard lock(received->mutex);
  ASSERT_EQ(received->frames.size(), static_cast<std::size_t>(got));
  std::optional<std::int64_t> previous;
  std::optional<double> previous_s;
  std::int64_t skipped = 0;
  for (const auto& [frame, ports] : received->frames) {
    const std::int64_t value = ports.at("out").get<std::int64_t>(), from = ports.at("frame").get<std::int64_t>();
    const double time_s = ports.at("time_s").get<double>();
    EXPECT_EQ(value, from) << "test.source's value is its frame number";
    if (previous) {
      EXPECT_GT(from, *previous) << "in order";
      EXPECT_GT(time_s, *previous_s) << "each with its own time";
      skipped += from - *previous - 1;
    }
    previous = from, previous_s = time_s;
  }
  EXPECT_EQ(static_cast<double>(skipped), metric(r, "recv", "frames_missed"));
  EXPECT_EQ(*previous, 299 + static_cast<std::int64_t>(dropped)) << "the last frame's number counts the ticks dropped";
}

TEST(NetTransport, GapsAndARestartedPublisherAreCountedAndForeignMessagesDropped) {
  auto received = std::make_shared<Received>();
  auto sub = runAsync(subscriber(5612), received);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  {
    BarePeer peer(5612);
    for (std::uint64_t f : {0, 1, 2, 5, 6}) peer.sendPacket(f, rhecs::Packet::of(static_cast<std::int64_t>(f)));  // 3, 4 lost
    peer.send({"hello"});                                                  // not CBOR of ours
    peer.send({std::string("\xa1\x65rhecs\x02", 8)});                      // another format version
    peer.sendPacket(7, rhecs::Packet::of(2.5));                            // a double where ints are carried
    for (std::uint64_t f : {0, 1}) peer.sendPacket(f, rhecs::Packet::of(static_cast<std::int64_t>(f)));  // started again
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const RunResult r = sub.get();
  ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
  EXPECT_EQ(metric(r, "recv", "received"), 7);
  EXPECT_EQ(metric(r, "recv", "gaps"), 1);
  EXPECT_EQ(metric(r, "recv", "frames_missed"), 2);
  EXPECT_EQ(metric(r, "recv", "restarts"), 1);
  EXPECT_EQ(metric(r, "recv", "refused"), 3);
}

TEST(NetTransport, StereoImagesArriveWhole) {
  auto received = std::make_shared<Received>();
  auto sub = runAsync(subscriber(5613, "stereo_images"), received);
  rhecs::StereoImages pair;
  for (int i = 0; i < 2; ++i) {
    pair.view[i] = rhecs::Image(640, 480, 1 + 2 * i);
    for (std::size_t k = 0; k < pair.view[i].pixels.size(); ++k) pair.view[i].pixels[k] = static_cast<std::uint8_t>(k * 7 + i);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  {
    BarePeer peer(5613);
    for (std::uint64_t f = 0; f < 5; ++f) peer.sendPacket(f, rhecs::Packet::of(pair));
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const RunResult r = sub.get();
  ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
  EXPECT_EQ(metric(r, "recv", "received"), 5);
  std::lock_guard lock(received->mutex);
  for (const auto& [frame, ports] : received->frames)
    for (int i = 0; i < 2; ++i) EXPECT_EQ(ports.at("out").get<rhecs::StereoImages>().view[i].pixels, pair.view[i].pixels);
}

TEST(NetTransport, ASubscriberWithNoPublisherFailsAfterItsTimeoutAndAPublisherOffThisMachineIsRefused) {
  auto l = rhecs::test::loadText(subscriber(5614, "int", 0.3), {"stages.recv.params.on_timeout=fail"});
  ASSERT_TRUE(l.ok()) << rhecs::test::allErrors(l);
  const RunResult r = rhecs::Engine(*l.pipeline).run();
  EXPECT_EQ(r.status, RunStatus::Failed);
  EXPECT_NE(r.error.find("no packet from tcp://127.0.0.1:5614 for 0.3 s (timeout_s)"), std::string::npos) << r.error;
  auto open = rhecs::test::loadText(publisher(5615, 1), {"stages.send.params.address=tcp://0.0.0.0:5615"});
  ASSERT_TRUE(open.ok()) << rhecs::test::allErrors(open);
  const RunResult o = rhecs::Engine(*open.pipeline).run();
  EXPECT_EQ(o.status, RunStatus::Failed);
  EXPECT_NE(o.error.find("is not this machine's only (127.0.0.1)"), std::string::npos) << o.error;
  auto bad = rhecs::test::loadText(publisher(5616, 1), {"stages.send.params.address=udp://x"});
  const RunResult b = rhecs::Engine(*bad.pipeline).run();
  EXPECT_NE(b.error.find("is not tcp://HOST:PORT"), std::string::npos) << b.error;
}
