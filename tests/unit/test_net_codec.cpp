// The packet codec (plugins/net/packet_codec.hpp): every core packet type round trip, images
// raw, PNG and JPEG, and what it refuses (foreign bytes, another type, pixels that do not fit).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>
#include <set>
#include <sstream>

#include "packet_codec.hpp"
#include "rhecs/domain/system_calibration.hpp"
#include "rhecs/domain/types.hpp"

namespace net = rhecs::net;
using rhecs::Packet;

namespace {

/// The header's and bodies' bytes, copied: what a socket would deliver.
struct Delivered {
  std::vector<std::uint8_t> header;
  std::vector<std::vector<std::uint8_t>> bodies;
  std::vector<net::Body> views() const {
    std::vector<net::Body> out;
    for (const auto& b : bodies) out.push_back({b.data(), b.size(), nullptr});
    return out;
  }
};

Delivered deliver(const net::Encoded& e) {
  Delivered d{e.header, {}};
  for (const net::Body& b : e.bodies) d.bodies.emplace_back(b.data, b.data + b.size);
  return d;
}

net::Stamped roundTrip(const Packet& p, net::EncodeOptions options = {}) {
  const Delivered d = deliver(net::encode({41, 0.6833, p}, options));
  net::Stamped s = net::decode(d.header.data(), d.header.size(), d.views(), p.typeName());
  EXPECT_EQ(s.frame, 41u);
  EXPECT_EQ(s.time_s, 0.6833);
  EXPECT_EQ(s.packet.typeName(), p.typeName());
  // Encoded again, the same bytes: nothing was lost either way.
  const Delivered again = deliver(net::encode(s, options));
  if (options.images != net::ImageEncoding::Jpeg) {
    EXPECT_EQ(again.header, d.header) << p.typeName();
    EXPECT_EQ(again.bodies, d.bodies) << p.typeName();
  }
  return s;
}

template <class T>
T back(const T& value, net::EncodeOptions options = {}) {
  return roundTrip(Packet::of(value), options).packet.template get<T>();
}

rhecs::Image noiseImage(int w, int h, int c, unsigned seed) {
  rhecs::Image im(w, h, c);
  std::mt19937 rng(seed);
  for (auto& p : im.pixels) p = static_cast<std::uint8_t>(rng());
  im.stamp_s = 12.25;
  return im;
}

/// A smooth image (JPEG's case): a gradient with a disc.
rhecs::Image smoothImage(int w, int h) {
  rhecs::Image im(w, h, 1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) im.at(x, y) = static_cast<std::uint8_t>((x + y) / 6 + (std::hypot(x - w / 2, y - h / 2) < h / 4 ? 80 : 0));
  return im;
}

rhecs::StereoPoint point(const std::string& name, double u) {
  rhecs::StereoPoint p;
  p.name = name;
  p.at[0] = {u, u / 3}, p.at[1] = {u + 0.125, -u};
  p.valid[0] = true, p.quality[0] = 0.5, p.quality[1] = std::nan("");
  return p;
}

}  // namespace

TEST(PacketCodec, EveryPacketTypeCoreDeclaresHasACodec) {
  // The names core registers, read from its headers: the codec's list must hold each.
  std::set<std::string> declared;
  const std::regex registered(R"re(RHECS_PACKET_TYPE\([^,]+,\s*"([^"]+)"\))re");
  for (const auto& entry : std::filesystem::recursive_directory_iterator(std::string(RHECS_SOURCE_DIR) + "/core/include")) {
    std::ifstream in(entry.path());
    std::stringstream text;
    text << in.rdbuf();
    const std::string s = text.str();
    for (std::sregex_iterator it(s.begin(), s.end(), registered), end; it != end; ++it) declared.insert((*it)[1]);
  }
  ASSERT_GE(declared.size(), 18u);
  const std::set<std::string> carried(net::codecTypes().begin(), net::codecTypes().end());
  EXPECT_EQ(carried, declared);
}

TEST(PacketCodec, ScalarsAndListsComeBackExactly) {
  EXPECT_EQ(back(0.1 + 0.2), 0.1 + 0.2);
  EXPECT_TRUE(std::isnan(back(std::nan(""))));
  EXPECT_EQ(back(std::int64_t{-1} << 62), std::int64_t{-1} << 62);
  EXPECT_EQ(back(true), true);
  EXPECT_EQ(back(std::string("tip \xc3\xa9")), "tip \xc3\xa9");
  EXPECT_EQ(back(std::vector<double>{1e-300, -0.0, 3.5}), (std::vector<double>{1e-300, -0.0, 3.5}));
}

TEST(PacketCodec, RawImagesComeBackPixelForPixelAndAreSentFromThePacketItself) {
  rhecs::StereoImages pair;
  pair.view[0] = noiseImage(640, 480, 1, 1), pair.view[1] = noiseImage(640, 480, 3, 2);
  const Packet p = Packet::of(pair);
  const net::Encoded e = net::encode({7, 0.1, p});
  ASSERT_EQ(e.bodies.size(), 2u);
  // No copy: the bodies are the packet's own pixels, held alive by the encoding.
  EXPECT_EQ(e.bodies[0].data, p.get<rhecs::StereoImages>().view[0].pixels.data());
  EXPECT_EQ(e.bodies[1].size, 640u * 480 * 3);
  EXPECT_LT(e.header.size(), 300u) << "the pixels are not in the header";
  const auto got = back(pair);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(got.view[i].pixels, pair.view[i].pixels);
    EXPECT_EQ(got.view[i].channels, pair.view[i].channels);
    EXPECT_EQ(got.view[i].stamp_s, 12.25);
  }
  EXPECT_EQ(back(noiseImage(3, 2, 3, 9)).pixels, noiseImage(3, 2, 3, 9).pixels);
}

TEST(PacketCodec, PngIsLosslessAndJpegIsSmallAndClose) {
  const rhecs::Image im = smoothImage(640, 480);
  const auto png = back(im, {net::ImageEncoding::Png, 90});
  EXPECT_EQ(png.pixels, im.pixels);
  const net::Encoded jpeg = net::encode({0, 0, Packet::of(im)}, {net::ImageEncoding::Jpeg, 90});
  EXPECT_LT(jpeg.bodies[0].size, im.pixels.size() / 10) << "a tenth of the raw bytes at most";
  const auto got = roundTrip(Packet::of(im), {net::ImageEncoding::Jpeg, 90}).packet.get<rhecs::Image>();
  double sum = 0;
  for (std::size_t k = 0; k < im.pixels.size(); ++k) sum += std::abs(int(got.pixels[k]) - int(im.pixels[k]));
  EXPECT_LT(sum / static_cast<double>(im.pixels.size()), 1.5) << "mean grey-level error";
  const rhecs::Image colour = noiseImage(64, 48, 3, 5);
  EXPECT_EQ(back(colour, {net::ImageEncoding::Png, 90}).pixels, colour.pixels);
}

TEST(PacketCodec, TheDomainTypesComeBackWithEveryField) {
  rhecs::JointState js;
  js.position_rad = {0.1, -0.2, 0.3}, js.velocity_rad_s = {1, 2, 3}, js.grasping = true;
  const auto js2 = back(js);
  EXPECT_EQ(js2.position_rad, js.position_rad);
  EXPECT_EQ(js2.velocity_rad_s, js.velocity_rad_s);
  EXPECT_TRUE(js2.grasping);
  rhecs::TrueJointState tj;
  tj.position_rad = {3, 2, 1};
  EXPECT_EQ(back(tj).position_rad, tj.position_rad);

  const auto cmd = back(rhecs::JointCommand{rhecs::JointCommandMode::Velocity, {0.5, 0, -0.5}, rhecs::GripAction::Release});
  EXPECT_EQ(cmd.mode, rhecs::JointCommandMode::Velocity);
  EXPECT_EQ(cmd.value, Eigen::Vector3d(0.5, 0, -0.5));
  EXPECT_EQ(cmd.grip, rhecs::GripAction::Release);
  rhecs::PanTiltCommand pt;
  pt.pan_rad[1] = 0.25, pt.tilt_rad[0] = -0.125;
  const auto pt2 = back(pt);
  EXPECT_EQ(pt2.pan_rad[1], 0.25);
  EXPECT_EQ(pt2.tilt_rad[0], -0.125);

  const auto px = back(rhecs::PixelFeatures{{point("fingertip", 300.5), point("pad", 12)}});
  ASSERT_EQ(px.points.size(), 2u);
  EXPECT_EQ(px.points[0].name, "fingertip");
  EXPECT_EQ(px.points[0].at[1], Eigen::Vector2d(300.625, -300.5));
  EXPECT_TRUE(px.points[0].valid[0]);
  EXPECT_FALSE(px.points[0].valid[1]);
  EXPECT_TRUE(std::isnan(px.points[1].quality[1]));
  EXPECT_EQ(back(rhecs::SensorFeatures{{point("a", 1e-3)}}).points[0].at[0], Eigen::Vector2d(1e-3, 1e-3 / 3));

  const auto w = back(rhecs::WorldPoints{{{"tip", {0.1, 0.2, 0.3}, true, 1e-4}}});
  ASSERT_EQ(w.points.size(), 1u);
  EXPECT_EQ(w.points[0].position_m, Eigen::Vector3d(0.1, 0.2, 0.3));
  EXPECT_EQ(w.points[0].quality, 1e-4);

  rhecs::GroundTruth g;
  g.time_s = 3.5, g.joints_rad = {1, 2, 3};
  g.features.push_back({"pad", {0.07, 0.03, 0}, {{1.5, 2.5}, {3.5, 4.5}}, {true, false}});
  const auto g2 = back(g);
  ASSERT_EQ(g2.features.size(), 1u);
  EXPECT_EQ(g2.features[0].pixel[1], Eigen::Vector2d(3.5, 4.5));
  EXPECT_FALSE(g2.features[0].visible[1]);
  EXPECT_EQ(g2.joints_rad, g.joints_rad);

  rhecs::Target t;
  t.phase = rhecs::TaskPhase::Carry, t.phase_entered_frame = 17, t.id = 4, t.feature = "pad";
  t.offset_m = {0.021, 0, 0.015}, t.reference_frame = 16, t.grip = rhecs::GripAction::Grasp;
  t.place = rhecs::PlaceGoal{"object_marker", "pad", {0.021, 0, 0.015}, Eigen::Vector4d(1, 2, 3, 4)};
  const auto t2 = back(t);
  EXPECT_EQ(t2.phase, rhecs::TaskPhase::Carry);
  EXPECT_EQ(t2.id, 4u);
  EXPECT_FALSE(t2.image_px);
  ASSERT_TRUE(t2.place && t2.place->taught_px);
  EXPECT_EQ(*t2.place->taught_px, Eigen::Vector4d(1, 2, 3, 4));
  EXPECT_EQ(t2.grip, rhecs::GripAction::Grasp);

  rhecs::ControlStatus st;
  st.target_id = 4, st.arrived = true, st.error_px = 0.04, st.goal_px = Eigen::Vector4d(5, 6, 7, 8), st.failure = "stuck";
  st.recent.frames = 120, st.recent.mean_px = 0.1, st.recent.swings = 3;
  const auto st2 = back(st);
  EXPECT_EQ(*st2.goal_px, *st.goal_px);
  EXPECT_EQ(st2.recent.frames, 120);
  EXPECT_TRUE(std::isnan(st2.recent.amplitude_px));
  EXPECT_EQ(st2.failure, "stuck");

  rhecs::FingertipObservation o;
  o.pose = "grid_3", o.joints_rad = {0.5, 0.6, 0.7}, o.pixel_px[1] = Eigen::Vector2d(320, 240);
  const auto o2 = back(o);
  EXPECT_FALSE(o2.pixel_px[0]);
  EXPECT_EQ(*o2.pixel_px[1], Eigen::Vector2d(320, 240));
}

TEST(PacketCodec, ForeignBytesAnotherTypeAndPixelsThatDoNotFitAreRefusedSayingWhy) {
  auto refused = [](const std::vector<std::uint8_t>& header, const std::vector<net::Body>& bodies, std::string_view type = {}) {
    try {
      net::decode(header.data(), header.size(), bodies, type);
    } catch (const net::CodecError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  std::mt19937 rng(3);
  for (int k = 0; k < 200; ++k) {  // random bytes: refused, never a crash
    std::vector<std::uint8_t> junk(rng() % 64);
    for (auto& b : junk) b = static_cast<std::uint8_t>(rng());
    EXPECT_NE(refused(junk, {}), "accepted");
  }
  EXPECT_NE(refused({}, {}).find("not CBOR"), std::string::npos);
  const auto cbor = [](const nlohmann::json& j) { return nlohmann::json::to_cbor(j); };
  EXPECT_NE(refused(cbor({{"hello", 1}}), {}).find("not a packet of rhecs's"), std::string::npos);
  EXPECT_NE(refused(cbor({{"rhecs", 2}}), {}).find("format version 2"), std::string::npos);

  const net::Encoded e = net::encode({1, 0, Packet::of(rhecs::JointState{})});
  EXPECT_NE(refused(e.header, {}, "joint_command").find("a packet of type 'joint_state' where 'joint_command' is carried"),
            std::string::npos);
  std::vector<std::uint8_t> cut(e.header.begin(), e.header.end() - 3);
  EXPECT_NE(refused(cut, {}), "accepted");
  auto h = nlohmann::json::from_cbor(e.header);
  h["value"]["position_rad"] = "up";
  EXPECT_NE(refused(cbor(h), {}).find("a malformed 'joint_state': 'position_rad' is not 3 numbers"), std::string::npos);
  h["value"].erase("position_rad");
  EXPECT_NE(refused(cbor(h), {}).find("no field 'position_rad'"), std::string::npos);

  const net::Encoded im = net::encode({1, 0, Packet::of(noiseImage(8, 4, 1, 1))});
  const Delivered d = deliver(im);
  EXPECT_NE(refused(d.header, {}).find("body 0 is missing"), std::string::npos);
  const std::vector<std::uint8_t> short_body(31);
  EXPECT_NE(refused(d.header, {{short_body.data(), short_body.size(), nullptr}}).find("31 bytes for 32"), std::string::npos);
  auto big = nlohmann::json::from_cbor(d.header);
  big["value"]["width"] = 1 << 20;
  EXPECT_NE(refused(cbor(big), d.views()).find("sides 1 to 16384, at most 64 Mpx"), std::string::npos);
  big["value"]["width"] = 16384, big["value"]["height"] = 16384;
  EXPECT_NE(refused(cbor(big), d.views()).find("at most 64 Mpx"), std::string::npos) << "refused before 768 MiB are allocated";
  big["value"]["width"] = 8000, big["value"]["height"] = 8000;
  EXPECT_NE(refused(cbor(big), d.views()).find("32 bytes for 64000000"), std::string::npos) << "refused before allocating";
  // Nested one-element arrays: nlohmann's reader recurses per level; refused, not a stack overflow.
  std::vector<std::uint8_t> deep(200000, 0x81);
  deep.push_back(0x00);
  EXPECT_NE(refused(deep, {}).find("nests deeper than 32 levels"), std::string::npos);
  EXPECT_NE(refused(std::vector<std::uint8_t>((1 << 20) + 1, 0xa0), {}).find("at most 1 MiB"), std::string::npos);
  auto png = nlohmann::json::from_cbor(d.header);
  png["value"]["encoding"] = "png";
  EXPECT_NE(refused(cbor(png), d.views()).find("png body does not decode"), std::string::npos);
  EXPECT_THROW(net::encode({0, 0, Packet::of(rhecs::StereoImages{})}), net::CodecError) << "an empty image";
}
