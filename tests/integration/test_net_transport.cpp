// The transport stages (net.publish → net.subscribe over ZeroMQ on 127.0.0.1): two pipelines in
// one process, and a bare ZeroMQ socket that sends what a real peer would not.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <future>
#include <map>
#include <mutex>
#include <thread>
#include <zmq.hpp>

#include "../unit/helpers.hpp"
#include "scratch.hpp"
#include "curve.hpp"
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

std::future<RunResult> runAsync(const std::string& yaml, std::shared_ptr<rhecs::RunWatcher> watcher = nullptr,
                                const std::vector<std::string>& overrides = {}) {
  auto l = rhecs::test::loadText(yaml, overrides);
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

namespace {

namespace fs = std::filesystem;

/// Three key pairs (the camera PC's publisher, the control PC's subscriber, a stranger's) and
/// the folder of the keys the publisher lets in: the control PC's only.
struct Keys {
  fs::path dir = fs::path(::testing::TempDir()) / ("rhecs_net_keys_" + std::to_string(::getpid()));
  Keys() {
    fs::remove_all(dir);
    fs::create_directories(dir / "allowed");
    for (const char* who : {"camera_pc", "control_pc", "stranger"}) rhecs::net::writeNewKeyPair((dir / who).string());
    fs::copy_file(dir / "control_pc.key", dir / "allowed/control_pc.key");
  }
  std::vector<std::string> publisher(const std::string& address) const {
    return {"stages.send.params.address=" + address, "stages.send.params.curve_secret_key=" + (dir / "camera_pc.key_secret").string(),
            "stages.send.params.curve_clients=" + (dir / "allowed").string()};
  }
  std::vector<std::string> subscriber(const std::string& who) const {
    return {"stages.recv.params.curve_secret_key=" + (dir / (who + ".key_secret")).string(),
            "stages.recv.params.curve_server_key=" + (dir / "camera_pc.key").string()};
  }
};

}  // namespace

TEST(NetCurve, AnAllowedSubscriberGetsThePacketsOverCurveFromAPublisherOnEveryAddress) {
  const Keys keys;
  auto received = std::make_shared<Received>();
  const int port = rhecs::test::freePort();
  auto sub = runAsync(subscriber(port), received, keys.subscriber("control_pc"));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  // Off 127.0.0.1 (every address) with its keys: allowed.
  auto pub = runAsync(publisher(port, 300), nullptr, keys.publisher("tcp://0.0.0.0:" + std::to_string(port)));
  const RunResult p = pub.get(), r = sub.get();
  ASSERT_EQ(p.status, RunStatus::Completed) << p.error;
  ASSERT_EQ(r.status, RunStatus::Completed) << r.error;
  EXPECT_EQ(metric(p, "send", "handshakes_allowed"), 1);
  EXPECT_EQ(metric(p, "send", "handshakes_refused"), 0);
  EXPECT_GT(metric(r, "recv", "received"), 200);  // the first few go before the handshake is done
  std::lock_guard lock(received->mutex);
  for (const auto& [frame, ports] : received->frames)  // the value is the publisher's frame number
    EXPECT_EQ(ports.at("out").get<std::int64_t>(), ports.at("frame").get<std::int64_t>());
}

TEST(NetCurve, AStrangersKeyIsRefusedAndCountedAndItsRunFailsSayingWhy) {
  const Keys keys;
  const int port = rhecs::test::freePort();
  const std::string at = "tcp://127.0.0.1:" + std::to_string(port);
  auto pub = runAsync(publisher(port, 600), nullptr, keys.publisher(at));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  auto run = [&](const std::vector<std::string>& sets) {
    auto l = rhecs::test::loadText(subscriber(port, "int", 1.0), sets);
    EXPECT_TRUE(l.ok()) << rhecs::test::allErrors(l);
    return l.ok() ? rhecs::Engine(*l.pipeline).run() : RunResult{};
  };
  std::vector<std::string> stranger = keys.subscriber("stranger");
  stranger.push_back("stages.recv.params.on_timeout=fail");
  const RunResult s = run(stranger);
  EXPECT_EQ(s.status, RunStatus::Failed);
  EXPECT_NE(s.error.find("the publisher at " + at + " refused this subscriber's CURVE key (ZAP status 400)"), std::string::npos) << s.error;
  // Without CURVE: the handshake fails at once on the mechanism.
  const RunResult n = run({"stages.recv.params.on_timeout=fail"});
  EXPECT_EQ(n.status, RunStatus::Failed);
  EXPECT_NE(n.error.find("the handshake with the publisher at " + at + " failed (ZMTP protocol error"), std::string::npos) << n.error;
  EXPECT_NE(n.error.find("it uses CURVE, this subscriber not"), std::string::npos) << n.error;
  // The control PC's own key but another server key: its handshakes fail, counted, and the
  // timeout says so.
  std::vector<std::string> wrong_server = keys.subscriber("control_pc");
  wrong_server.back() = "stages.recv.params.curve_server_key=" + (keys.dir / "stranger.key").string();
  wrong_server.push_back("stages.recv.params.on_timeout=fail");
  const RunResult w = run(wrong_server);
  EXPECT_EQ(w.status, RunStatus::Failed);
  EXPECT_NE(w.error.find("handshakes with it failed (is curve_server_key the publisher's key?)"), std::string::npos) << w.error;
  const RunResult p = pub.get();
  ASSERT_EQ(p.status, RunStatus::Completed) << p.error;
  EXPECT_GE(metric(p, "send", "handshakes_refused"), 1);
  EXPECT_EQ(metric(p, "send", "handshakes_allowed"), 0);
}

TEST(NetCurve, KeyFilesAreReadAsZeroMQWritesThemAndCheckedNamingTheFile) {
  const Keys keys;
  // The client pair of ZeroMQ's zmq_curve(7): its secret key gives its public key.
  const fs::path man = keys.dir / "man_page.key_secret";
  std::ofstream(man) << "curve\n    secret-key = \"D:)Q[IlAW!ahhC2ac:9*A}h:p?([4%wOTJ%JR%cs\"\n";
  fs::permissions(man, fs::perms::owner_read | fs::perms::owner_write);
  EXPECT_EQ(rhecs::net::readSecretKeyFile(man.string()).public_z85, "Yne@$w-vo<fVvi]a<NY6T1ed:M$fCG*[IaLV{hID");
  // A pair written by rhecs reads back, public and secret agreeing.
  const auto pair = rhecs::net::readSecretKeyFile((keys.dir / "camera_pc.key_secret").string());
  EXPECT_EQ(rhecs::net::readPublicKeyFile((keys.dir / "camera_pc.key").string()), pair.public_z85);
  auto refused = [](const std::function<void()>& read, const std::string& why) {
    try {
      read();
      ADD_FAILURE() << "not refused: " << why;
    } catch (const rhecs::net::KeyError& e) {
      EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
    }
  };
  fs::permissions(man, fs::perms::group_read | fs::perms::others_read, fs::perm_options::add);
  refused([&] { rhecs::net::readSecretKeyFile(man.string()); }, "others may read this secret key (mode 644): chmod 600 it");
  refused([&] { rhecs::net::readSecretKeyFile((keys.dir / "camera_pc.key").string()); }, "no secret-key");
  refused([&] { rhecs::net::readPublicKeyFile((keys.dir / "missing.key").string()); }, "missing.key");
  std::ofstream(keys.dir / "short.key") << "curve\n    public-key = \"tooshort\"\n";
  refused([&] { rhecs::net::readPublicKeyFile((keys.dir / "short.key").string()); }, "no public-key");
  fs::create_directories(keys.dir / "empty");
  refused([&] { rhecs::net::readAllowedKeys((keys.dir / "empty").string()); }, "holds no NAME.key file");
  // In a pipeline: the run fails at its start naming the stage's file.
  const int port = rhecs::test::freePort();
  auto bad = rhecs::test::loadText(publisher(port, 1), {"stages.send.params.curve_secret_key=" + man.string(),
                                                        "stages.send.params.curve_clients=" + (keys.dir / "allowed").string()});
  ASSERT_TRUE(bad.ok()) << rhecs::test::allErrors(bad);
  const RunResult b = rhecs::Engine(*bad.pipeline).run();
  EXPECT_EQ(b.status, RunStatus::Failed);
  EXPECT_NE(b.error.find(man.string() + ": others may read"), std::string::npos) << b.error;
  auto half = rhecs::test::loadText(subscriber(port), {"stages.recv.params.curve_server_key=" + (keys.dir / "camera_pc.key").string()});
  ASSERT_TRUE(half.ok()) << rhecs::test::allErrors(half);
  EXPECT_NE(rhecs::Engine(*half.pipeline).run().error.find("CURVE needs both"), std::string::npos);
}
