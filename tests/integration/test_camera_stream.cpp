// The digital twin's cameras (issue 15): the simulator's views published by io.stream_out (raw
// frames, both views side by side, over TCP on 127.0.0.1) from one `rhecs run`, and read by
// camera.stereo (tcp://HOST:PORT, split: side_by_side) in another, as a rig reads real cameras.
// What the rig reads is what the simulator rendered, pixel for pixel; the publisher killed or
// frozen fails the rig's run naming its camera stage; a port in use or a bad pipeline fails the
// publisher's start naming its stage; a publisher with no reader, or a reader that does not read,
// never waits. And the latency the stream adds, publish → grab.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string_view>
#include <thread>
#include <utility>
#include <vector>

#include "frame_source.hpp"
#include "gst_publisher.hpp"
#include "scratch.hpp"

extern char** environ;
namespace fs = std::filesystem;
using namespace std::chrono_literals;

namespace {

using Clock = std::chrono::steady_clock;

fs::path freshDir(const std::string& name) {
  const fs::path d = rhecs::test::scratchDir("camera_stream") / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

using rhecs::test::freePort;

/// A TCP connection to 127.0.0.1:port, -1 if refused.
int connectTo(int port) {
  const int s = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  if (::connect(s, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) return s;
  ::close(s);
  return -1;
}

/// A `rhecs run` of its own, its output and errors in files; killed if the test leaves it running.
struct Process {
  pid_t pid = -1;
  fs::path out, err;
  int exit_code = -1;

  Process() = default;
  Process(Process&& o) noexcept
      : pid(std::exchange(o.pid, -1)), out(std::move(o.out)), err(std::move(o.err)), exit_code(o.exit_code) {}
  Process& operator=(Process&&) = delete;
  ~Process() {
    if (pid <= 0) return;
    ::kill(pid, SIGKILL);
    ::waitpid(pid, nullptr, 0);
  }

  /// Waits at most timeout for the end; the exit status, or -1 (then it is killed).
  int wait(std::chrono::duration<double> timeout = 20s) {
    const auto until = Clock::now() + timeout;
    int status = 0;
    while (::waitpid(pid, &status, WNOHANG) == 0) {
      if (Clock::now() > until) {
        ::kill(pid, SIGKILL);
        ::waitpid(pid, &status, 0);
        pid = -1;
        ADD_FAILURE() << "the run did not end in time; killed";
        return exit_code = -1;
      }
      std::this_thread::sleep_for(10ms);
    }
    pid = -1;
    return exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  /// Still running (its end, if it came, is left for wait() to collect).
  bool running() const {
    siginfo_t info{};
    return pid > 0 && ::waitid(P_PID, static_cast<id_t>(pid), &info, WEXITED | WNOHANG | WNOWAIT) == 0 && info.si_pid == 0;
  }
  std::string errors() const { return rhecs::test::slurp(err); }
};

Process spawnRun(const fs::path& yaml, const std::string& tag) {
  Process p;
  p.out = yaml.parent_path() / (tag + ".out");
  p.err = yaml.parent_path() / (tag + ".err");
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, p.out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&actions, 2, p.err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::vector<std::string> args = {RHECS_BINARY, "run", "--log-level", "info", yaml.string()};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  EXPECT_EQ(posix_spawn(&p.pid, RHECS_BINARY, &actions, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&actions);
  return p;
}

/// Waits until something listens on the port (the publisher has started), the connection closed at
/// once; false if `p` ended first or nothing listened within the timeout.
bool waitListening(Process& p, int port, std::chrono::duration<double> timeout = 10s) {
  const auto until = Clock::now() + timeout;
  while (Clock::now() < until) {
    if (const int s = connectTo(port); s >= 0) return ::close(s), true;
    if (!p.running()) return false;
    std::this_thread::sleep_for(20ms);
  }
  return false;
}

/// Waits until the rig's camera has opened (its first frame in) and then a little more, so that
/// frames flow; false if it ended first or took longer than the timeout (a slow sanitizer build
/// takes seconds to start).
bool waitStreaming(Process& rig, std::chrono::duration<double> timeout = 20s) {
  const auto until = Clock::now() + timeout;
  while (Clock::now() < until) {
    if (rig.errors().find("opened GStreamer stream") != std::string::npos) {
      std::this_thread::sleep_for(500ms);
      return rig.running();
    }
    if (!rig.running()) return false;
    std::this_thread::sleep_for(20ms);
  }
  return false;
}

std::string lastLine(const std::string& text) {
  std::string t = text;
  while (!t.empty() && t.back() == '\n') t.pop_back();
  const auto at = t.rfind('\n');
  return at == std::string::npos ? t : t.substr(at + 1);
}

fs::path write(const fs::path& dir, const std::string& name, const std::string& text) {
  std::ofstream(dir / name) << text;
  return dir / name;
}

/// The simulated rig's two cameras (640×480 grey, pixel noise: every frame differs), published side
/// by side on 127.0.0.1:port and recorded as PNG files in `record` (if not empty).
std::string publisherYaml(int port, const fs::path& record, const std::string& run, const std::string& stream_params = "",
                          const std::string& mode = "grey") {
  std::string y = R"(name: twin_cameras
resources:
  world: { type: sim.world, params: { seed: 1 } }
stages:
  cameras: { type: sim.stereo_camera, params: { world: world, noise_sigma: 2.0, antialias: 1, mode: )" +
                  mode + R"( } }
  stream:  { type: io.stream_out, in: { images: cameras.images }, params: { mode: )" +
                  mode + ", port: " + std::to_string(port) + stream_params + R"( } }
)";
  if (!record.empty())
    y += "  record:  { type: io.stereo_recorder, in: { images: cameras.images }, params: { directory: " + record.string() +
         " } }\n";
  return y + "run: " + run + "\n";
}

/// The rig: only real-device stages, its cameras the stream.
std::string rigYaml(int port, const fs::path& record, const std::string& run, double timeout_s = 2,
                    const std::string& mode = "grey") {
  std::string y = R"(name: twin_rig
stages:
  cameras: { type: camera.stereo, params: { left: "tcp://127.0.0.1:)" +
                  std::to_string(port) + R"(", split: side_by_side, width_px: 1280, height_px: 480, fps: 20, mode: )" + mode +
                  ", timeout_s: " + std::to_string(timeout_s) + R"( } }
)";
  if (!record.empty())
    y += "  record:  { type: io.stereo_recorder, in: { images: cameras.images }, params: { directory: " + record.string() +
         " } }\n";
  return y + "run: " + run + "\n";
}

/// Each recorded frame (both views' PNGs) by its pixels: a hash of the two views → frame number.
struct Recording {
  std::map<std::size_t, std::uint64_t> frame_of;
  std::vector<std::uint64_t> frames;  // in order
  std::map<std::uint64_t, std::pair<cv::Mat, cv::Mat>> views;
};

std::size_t hashViews(const cv::Mat& a, const cv::Mat& b) {
  auto h = [](const cv::Mat& m) {
    return std::hash<std::string_view>{}(std::string_view(reinterpret_cast<const char*>(m.data), m.total() * m.elemSize()));
  };
  return h(a) * 1000003u ^ h(b);
}

Recording readRecording(const fs::path& dir) {
  Recording r;
  std::vector<fs::path> lefts;
  for (const auto& e : fs::directory_iterator(dir / "left"))
    if (e.path().extension() == ".png") lefts.push_back(e.path());
  std::sort(lefts.begin(), lefts.end());
  for (const fs::path& l : lefts) {
    const std::uint64_t n = std::stoull(l.stem().string());
    cv::Mat a = cv::imread(l.string(), cv::IMREAD_UNCHANGED),
            b = cv::imread((dir / "right" / l.filename()).string(), cv::IMREAD_UNCHANGED);
    if (a.empty() || b.empty()) continue;
    r.frame_of[hashViews(a, b)] = n;
    r.frames.push_back(n);
    r.views[n] = {a, b};
  }
  return r;
}

}  // namespace

/// The simulator publishing at 20 frames/s of wall time until interrupted; the rig reads `frames`
/// pairs; every one must be one the simulator rendered, bit for bit, in order. The frames lost.
void publishAndRead(const std::string& mode, std::size_t frames) {
  const fs::path d = freshDir("pixels_" + mode);
  const int port = freePort();
  Process pub = spawnRun(
      write(d, "publisher.yaml", publisherYaml(port, d / "published", "{ frames: 0, clock: realtime, rate_hz: 20 }", "", mode)),
      "pub");
  ASSERT_TRUE(waitListening(pub, port)) << pub.errors();
  const rhecs::test::ToolResult rig = rhecs::test::runTool(
      d, {"run",
          write(d, "rig.yaml", rigYaml(port, d / "read", "{ frames: " + std::to_string(frames) + ", clock: source }", 2, mode))
              .string()});
  ::kill(pub.pid, SIGINT);
  EXPECT_EQ(pub.wait(), 130) << pub.errors();
  ASSERT_EQ(rig.exit_code, 0) << rig.err;
  EXPECT_NE(pub.errors().find("publishing on tcp://127.0.0.1:" + std::to_string(port)), std::string::npos) << pub.errors();
  EXPECT_NE(pub.errors().find("1 client connected"), std::string::npos) << pub.errors();

  const Recording published = readRecording(d / "published"), read = readRecording(d / "read");
  ASSERT_EQ(read.frames.size(), frames);
  // Every frame read is one the simulator rendered, bit for bit, in the order rendered.
  std::vector<std::uint64_t> matched;
  for (std::uint64_t n : read.frames) {
    const auto& [l, r] = read.views.at(n);
    EXPECT_EQ(l.size(), cv::Size(640, 480));
    EXPECT_EQ(l.channels(), mode == "bgr" ? 3 : 1);
    const auto it = published.frame_of.find(hashViews(l, r));
    if (it == published.frame_of.end()) {
      ADD_FAILURE() << "frame " << n << " read is none of the " << published.frames.size() << " published";
      continue;
    }
    const auto& [pl, pr] = published.views.at(it->second);
    EXPECT_EQ(cv::norm(l, pl, cv::NORM_INF), 0);
    EXPECT_EQ(cv::norm(r, pr, cv::NORM_INF), 0);
    if (!matched.empty()) {
      EXPECT_GT(it->second, matched.back()) << "frames out of order";
    }
    matched.push_back(it->second);
  }
  ASSERT_FALSE(matched.empty());
  // Lost: frames published while the rig read that it did not get. The rig takes the newest pair,
  // as from real cameras: the frames its graph was too busy for (two PNG encodes each; many on a
  // loaded machine) it skipped and counted (frames_skipped); the rest the stream lost.
  const auto published_between =
      static_cast<std::size_t>(std::count_if(published.frames.begin(), published.frames.end(),
                                             [&](std::uint64_t n) { return n >= matched.front() && n <= matched.back(); }));
  const std::size_t lost = published_between - matched.size();
  const std::string key = "cameras.frames_skipped = ";
  const auto at = rig.out.find(key);
  ASSERT_NE(at, std::string::npos) << rig.out;
  const long skipped = std::stol(rig.out.substr(at + key.size()));
  const long stream_lost = std::max(0L, static_cast<long>(lost) - skipped);
  std::cout << mode << ": published " << published_between << " frames while the rig read; read " << matched.size() << ", lost "
            << lost << " (skipped by the rig's busy graph " << skipped << ", by the stream " << stream_lost << ")\n";
  ::testing::Test::RecordProperty("frames_lost_" + mode, static_cast<int>(lost));
  ::testing::Test::RecordProperty("frames_lost_by_the_stream_" + mode, static_cast<int>(stream_lost));
  EXPECT_LE(stream_lost, std::max<long>(2, static_cast<long>(published_between) / 10))
      << "the stream lost frames the rig did not skip";
  fs::remove_all(d);
}

TEST(CameraStream, TheRigReadsTheSimulatorsPublishedFramesPixelForPixel) { publishAndRead("grey", 45); }

TEST(CameraStream, InColourToo) { publishAndRead("bgr", 20); }

TEST(CameraStream, ThePublisherKilledEndsTheRigsRunAsAFailureNamingItsCamera) {
  const fs::path d = freshDir("killed");
  const int port = freePort();
  Process pub =
      spawnRun(write(d, "publisher.yaml", publisherYaml(port, {}, "{ frames: 0, clock: realtime, rate_hz: 20 }")), "pub");
  ASSERT_TRUE(waitListening(pub, port)) << pub.errors();
  // timeout_s 10: what ends the run is the stream's end (the connection closed), not a stall.
  Process rig = spawnRun(write(d, "rig.yaml", rigYaml(port, {}, "{ frames: 0, clock: source }", 10)), "rig");
  ASSERT_TRUE(waitStreaming(rig)) << rig.errors();
  ::kill(pub.pid, SIGKILL);
  pub.wait();
  const auto killed = Clock::now();
  EXPECT_EQ(rig.wait(), 1);
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - killed).count(), 8.0)
      << "ended by the stall timeout, not the stream's end";
  const std::string last = lastLine(rig.errors());
  EXPECT_NE(last.find("rhecs: stage 'cameras' (camera.stereo) failed on frame "), std::string::npos) << rig.errors();
  EXPECT_NE(last.find("GStreamer stream 'tcp://127.0.0.1:" + std::to_string(port) + "': the stream ended"), std::string::npos)
      << last;
  fs::remove_all(d);
}

TEST(CameraStream, ThePublisherFrozenStallsTheRigsRunNamingItsCamera) {
  const fs::path d = freshDir("frozen");
  const int port = freePort();
  Process pub =
      spawnRun(write(d, "publisher.yaml", publisherYaml(port, {}, "{ frames: 0, clock: realtime, rate_hz: 20 }")), "pub");
  ASSERT_TRUE(waitListening(pub, port)) << pub.errors();
  Process rig = spawnRun(write(d, "rig.yaml", rigYaml(port, {}, "{ frames: 0, clock: source }", 0.5)), "rig");
  ASSERT_TRUE(waitStreaming(rig)) << rig.errors();
  ::kill(pub.pid, SIGSTOP);  // alive, its connection open, sending nothing
  EXPECT_EQ(rig.wait(), 1);
  ::kill(pub.pid, SIGKILL);
  pub.wait();
  const std::string last = lastLine(rig.errors());
  EXPECT_NE(last.find("rhecs: stage 'cameras' (camera.stereo) failed on frame "), std::string::npos) << rig.errors();
  EXPECT_NE(last.find("no frame for 0.5 s (timeout_s)"), std::string::npos) << last;
  fs::remove_all(d);
}

TEST(CameraStream, APortInUseOrABadPipelineFailsThePublishersStartNamingItsStage) {
  const fs::path d = freshDir("faults");
  const int port = freePort();
  {  // someone else listens on the port
    const int s = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    ASSERT_EQ(::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    ASSERT_EQ(::listen(s, 1), 0);
    const auto r = rhecs::test::runTool(d, {"run", write(d, "busy.yaml", publisherYaml(port, {}, "{ frames: 5 }")).string()});
    ::close(s);
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_NE(lastLine(r.err).find("rhecs: stage 'stream' (io.stream_out) failed to start: GStreamer pipeline 'appsrc ! "
                                   "tcpserversink host=127.0.0.1 port=" +
                                   std::to_string(port)),
              std::string::npos)
        << r.err;
    EXPECT_NE(lastLine(r.err).find("Address already in use"), std::string::npos) << r.err;
  }
  const auto missing = rhecs::test::runTool(
      d,
      {"run",
       write(d, "missing.yaml", publisherYaml(port, {}, "{ frames: 5 }", ", pipeline: \"appsrc ! no_such_element\"")).string()});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(lastLine(missing.err)
                .find("rhecs: stage 'stream' (io.stream_out) failed to start: GStreamer pipeline 'appsrc ! no_such_element': "
                      "cannot be built: no element \"no_such_element\""),
            std::string::npos)
      << missing.err;
  const auto no_appsrc = rhecs::test::runTool(
      d,
      {"run",
       write(d, "no_appsrc.yaml", publisherYaml(port, {}, "{ frames: 5 }", ", pipeline: \"videotestsrc ! fakesink\"")).string()});
  EXPECT_EQ(no_appsrc.exit_code, 1);
  EXPECT_NE(lastLine(no_appsrc.err).find("failed to start: GStreamer pipeline 'videotestsrc ! fakesink': it has no appsrc"),
            std::string::npos)
      << no_appsrc.err;
  // A port outside 0-65535 is the pipeline file's error (exit 2, nothing run).
  const auto bad_port =
      rhecs::test::runTool(d, {"run", write(d, "bad_port.yaml", publisherYaml(70000, {}, "{ frames: 5 }")).string()});
  EXPECT_EQ(bad_port.exit_code, 2) << bad_port.err;
  EXPECT_NE(bad_port.err.find("port"), std::string::npos) << bad_port.err;
  // The rig with nothing published, and with a stream whose size it was not told.
  const auto nobody =
      rhecs::test::runTool(d, {"run", write(d, "nobody.yaml", rigYaml(port, {}, "{ frames: 5, clock: source }")).string()});
  EXPECT_EQ(nobody.exit_code, 1);
  EXPECT_NE(lastLine(nobody.err)
                .find("rhecs: stage 'cameras' (camera.stereo) failed to start: cannot open GStreamer stream 'tcp://127.0.0.1:" +
                      std::to_string(port) + "'"),
            std::string::npos)
      << nobody.err;
  EXPECT_NE(lastLine(nobody.err).find("is its io.stream_out running"), std::string::npos) << nobody.err;
  std::string no_size = rigYaml(port, {}, "{ frames: 5, clock: source }");
  no_size.replace(no_size.find("width_px: 1280, height_px: 480, "), std::strlen("width_px: 1280, height_px: 480, "), "");
  const auto unsized = rhecs::test::runTool(d, {"run", write(d, "unsized.yaml", no_size).string()});
  EXPECT_EQ(unsized.exit_code, 1);
  EXPECT_NE(lastLine(unsized.err).find("give width_px and height_px"), std::string::npos) << unsized.err;
  fs::remove_all(d);
}

TEST(CameraStream, ThePublisherNeverWaitsNeitherWithNoReaderNorWithAReaderThatDoesNotRead) {
  const fs::path d = freshDir("never_waits");
  const int port = freePort();
  // As fast as the simulator renders: 120 frames with nobody connected.
  auto started = Clock::now();
  const auto alone =
      rhecs::test::runTool(d, {"run", write(d, "alone.yaml", publisherYaml(port, {}, "{ frames: 120 }")).string()});
  EXPECT_EQ(alone.exit_code, 0) << alone.err;
  EXPECT_NE(alone.out.find("frames_published"), std::string::npos) << alone.out;
  const double alone_s = std::chrono::duration<double>(Clock::now() - started).count();
  // A client that connects and never reads: its socket's buffers fill, the sink skips it on to the
  // newest frame, and the publisher goes on at the same pace.
  Process pub = spawnRun(write(d, "stuck.yaml", publisherYaml(port, {}, "{ frames: 240 }")), "pub");
  ASSERT_TRUE(waitListening(pub, port)) << pub.errors();
  const int stuck = connectTo(port);
  ASSERT_GE(stuck, 0);
  started = Clock::now();
  EXPECT_EQ(pub.wait(40s), 0) << pub.errors();  // ~1 s in Release, ~6 s under ASan
  ::close(stuck);
  std::cout << "120 frames with no client: " << alone_s << " s (the whole run); 240 with a client that never reads: "
            << std::chrono::duration<double>(Clock::now() - started).count() << " s\n";
  fs::remove_all(d);
}

// A pipeline that takes 100 ms a frame (identity sleep-time): pushing never waits for it; what it
// has not taken beyond queue_frames is dropped, and counted.
TEST(CameraStream, APipelineThatIsBehindNeverHoldsUpThePublisherAndItsDropsAreCounted) {
  rhecs::io::GstPublisher pub("appsrc ! identity sleep-time=100000 ! fakesink", 60, 2);
  const rhecs::Image frame(640, 480, 1, 7);
  double slowest_ms = 0;
  for (int i = 0; i < 30; ++i) {
    const auto t = Clock::now();
    pub.push(frame);
    slowest_ms = std::max(slowest_ms, std::chrono::duration<double, std::milli>(Clock::now() - t).count());
  }
  const rhecs::io::PublisherCounts n = pub.counts();
  EXPECT_EQ(n.pushed, 30u);
  EXPECT_GE(n.dropped, 20u) << "30 frames at once into a pipeline that takes one in 100 ms";
  EXPECT_EQ(n.clients, -1);  // no tcpserversink to say
  EXPECT_LT(slowest_ms, 50) << "a push waited for the pipeline";
  // A frame of another size than the stream's first: refused, naming both.
  try {
    pub.push(rhecs::Image(320, 240, 1));
    ADD_FAILURE() << "a 320x240 frame into a 640x480 stream";
  } catch (const rhecs::io::StreamError& e) {
    EXPECT_NE(std::string(e.what()).find("a 320x240 frame with 1 channel(s), the stream is 640x480 with 1"), std::string::npos)
        << e.what();
  }
  pub.close(0.1);
}

// The latency the stream adds: a frame's push into the publisher → the reader's grab (both on
// CLOCK_MONOTONIC, one machine), through the same classes as io.stream_out and camera.stereo.
TEST(CameraStream, LatencyFromPublishToGrab) {
  const int port = freePort();
  rhecs::io::GstPublisher pub(rhecs::io::tcpServerPipeline("127.0.0.1", port), 60);
  constexpr int kFrames = 150;
  // Atomic: what orders the write before the read is the socket, which ThreadSanitizer does not
  // see.
  std::vector<std::atomic<double>> pushed_s(kFrames);
  std::atomic<bool> stop{false};
  auto now_s = [] { return std::chrono::duration<double>(Clock::now().time_since_epoch()).count(); };
  std::thread publisher([&] {
    rhecs::Image frame(1280, 480, 1, 100);
    for (int i = 0; i < kFrames && !stop; ++i) {
      std::memcpy(frame.pixels.data(), &i, sizeof i);  // the frame's number in its first pixels
      pushed_s[i].store(now_s());
      pub.push(frame);
      std::this_thread::sleep_for(std::chrono::microseconds(16667));
    }
    pub.close();  // the reader sees the stream end
  });
  rhecs::camera::CaptureSpec spec;
  spec.uri = "tcp://127.0.0.1:" + std::to_string(port);
  spec.width_px = 1280, spec.height_px = 480, spec.fps = 60;
  std::vector<double> latency_ms;
  try {
    std::unique_ptr<rhecs::camera::FrameSource> reader = rhecs::camera::openSource(spec);
    while (reader->grab()) {
      const rhecs::Image im = reader->retrieve();
      int i = -1;
      std::memcpy(&i, im.pixels.data(), sizeof i);
      if (i < 0 || i >= kFrames) {
        ADD_FAILURE() << "frame number " << i;
        break;
      }
      latency_ms.push_back((im.stamp_s - pushed_s[i].load()) * 1e3);
    }
    ADD_FAILURE() << "a live stream's end is not the end of a file";
  } catch (const rhecs::camera::SourceError& e) {
    EXPECT_EQ(e.kind(), rhecs::camera::SourceError::Kind::Ended) << e.what();
  }
  stop = true;
  publisher.join();
  ASSERT_GE(latency_ms.size(), 50u);
  std::sort(latency_ms.begin(), latency_ms.end());
  const double median = latency_ms[latency_ms.size() / 2], p95 = latency_ms[latency_ms.size() * 95 / 100];
  std::cout << "publish → grab, 1280x480 GRAY8 at 60 frames/s over " << latency_ms.size() << " frames: median " << median
            << " ms, 95th percentile " << p95 << " ms, max " << latency_ms.back() << " ms\n";
  RecordProperty("latency_median_ms", std::to_string(median));
  EXPECT_GT(latency_ms.front(), 0);
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  // Instrumented, the reader falls behind 60 frames/s and the frames queue in the sockets: the
  // figure is a Release one.
  GTEST_SKIP() << "latency not judged in a sanitizer build";
#endif
  EXPECT_LT(median, 20) << "a local stream should add a few ms, not a frame period";
}
