#include "packet_codec.hpp"

#include <cmath>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "image_mat.hpp"
#include "rhecs/domain/system_calibration.hpp"
#include "rhecs/domain/types.hpp"

namespace rhecs::net {

namespace {

using json = nlohmann::json;
constexpr int kVersion = 1;
constexpr int kMaxImageSide = 1 << 14;
constexpr std::uint64_t kMaxImagePixels = std::uint64_t{1} << 26;  // 64 Mpx: 192 MiB as BGR
constexpr std::size_t kMaxHeaderBytes = std::size_t{1} << 20;
constexpr std::size_t kMaxDepth = 32;

/// A first pass over a header that only counts its nesting: nlohmann's CBOR reader recurses per
/// level, and a header of nested one-element arrays (0x81 0x81 …) would overflow the stack. A
/// SAX callback that says no stops the reader before it goes deeper.
struct NestingLimit final : nlohmann::json_sax<json> {
  std::size_t depth = 0;
  bool deeper() { return ++depth <= kMaxDepth; }
  bool null() override { return true; }
  bool boolean(bool) override { return true; }
  bool number_integer(number_integer_t) override { return true; }
  bool number_unsigned(number_unsigned_t) override { return true; }
  bool number_float(number_float_t, const string_t&) override { return true; }
  bool string(string_t&) override { return true; }
  bool binary(binary_t&) override { return true; }
  bool start_object(std::size_t) override { return deeper(); }
  bool key(string_t&) override { return true; }
  bool end_object() override { return --depth, true; }
  bool start_array(std::size_t) override { return deeper(); }
  bool end_array() override { return --depth, true; }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override { return false; }
};

/// Where an encoded value's bodies go, and what keeps raw pixels alive meanwhile (the packet's
/// value, set by the image types).
struct Out {
  const EncodeOptions& options;
  std::shared_ptr<const void> keep;
  std::vector<Body>& bodies;
};
struct In {
  const std::vector<Body>& bodies;
};

// --- reading fields, each refusal naming the field --------------------------------------------

const json& field(const json& j, const char* key) {
  if (!j.is_object()) throw CodecError(std::string("expected an object holding '") + key + "'");
  const auto it = j.find(key);
  if (it == j.end()) throw CodecError(std::string("no field '") + key + "'");
  return *it;
}
double number(const json& j, const char* key) {
  const json& v = field(j, key);
  if (!v.is_number()) throw CodecError(std::string("'") + key + "' is not a number");
  return v.get<double>();
}
std::uint64_t count(const json& j, const char* key) {
  const json& v = field(j, key);
  if (!v.is_number_unsigned()) throw CodecError(std::string("'") + key + "' is not a count");
  return v.get<std::uint64_t>();
}
bool flag(const json& j, const char* key) {
  const json& v = field(j, key);
  if (!v.is_boolean()) throw CodecError(std::string("'") + key + "' is not true or false");
  return v.get<bool>();
}
std::string text(const json& j, const char* key) {
  const json& v = field(j, key);
  if (!v.is_string()) throw CodecError(std::string("'") + key + "' is not text");
  return v.get<std::string>();
}
const json& list(const json& j, const char* key, std::size_t n = 0) {
  const json& v = field(j, key);
  if (!v.is_array() || (n && v.size() != n))
    throw CodecError(std::string("'") + key + "' is not a list" + (n ? " of " + std::to_string(n) : std::string()));
  return v;
}

template <int N>
json vec(const Eigen::Matrix<double, N, 1>& v) {
  json a = json::array();
  for (int i = 0; i < N; ++i) a.push_back(v[i]);
  return a;
}
template <int N>
Eigen::Matrix<double, N, 1> vecOf(const json& a, const char* what) {
  if (!a.is_array() || a.size() != N) throw CodecError(std::string("'") + what + "' is not " + std::to_string(N) + " numbers");
  Eigen::Matrix<double, N, 1> v;
  for (int i = 0; i < N; ++i) {
    if (!a[static_cast<std::size_t>(i)].is_number()) throw CodecError(std::string("'") + what + "' holds a non-number");
    v[i] = a[static_cast<std::size_t>(i)].get<double>();
  }
  return v;
}
template <int N>
Eigen::Matrix<double, N, 1> vecAt(const json& j, const char* key) {
  return vecOf<N>(field(j, key), key);
}
template <int N>
json optionalVec(const std::optional<Eigen::Matrix<double, N, 1>>& v) {
  return v ? vec<N>(*v) : json(nullptr);
}
template <int N>
std::optional<Eigen::Matrix<double, N, 1>> optionalVecAt(const json& j, const char* key) {
  const json& v = field(j, key);
  if (v.is_null()) return std::nullopt;
  return vecOf<N>(v, key);
}
template <class E>
E enumAt(const json& j, const char* key, int n) {
  const json& v = field(j, key);
  if (!v.is_number_integer() || v.get<int>() < 0 || v.get<int>() >= n) throw CodecError(std::string("'") + key + "' is out of range");
  return static_cast<E>(v.get<int>());
}

// --- images -------------------------------------------------------------------------------------

/// The sides and channels an image may have (checked before anything is allocated for it).
std::string imageProblem(std::uint64_t w, std::uint64_t h, std::uint64_t c) {
  if (w >= 1 && h >= 1 && w <= kMaxImageSide && h <= kMaxImageSide && w * h <= kMaxImagePixels && (c == 1 || c == 3)) return "";
  return "an image of " + std::to_string(w) + "x" + std::to_string(h) + "x" + std::to_string(c) +
         " (1 or 3 channels, sides 1 to 16384, at most 64 Mpx)";
}


json imageOut(const Image& im, Out& out) {
  const auto w = static_cast<std::uint64_t>(std::max(im.width, 0)), h = static_cast<std::uint64_t>(std::max(im.height, 0));
  const auto c = static_cast<std::uint64_t>(std::max(im.channels, 0));
  if (const std::string why = imageProblem(w, h, c); !why.empty()) throw CodecError(why + " cannot be sent");
  if (im.pixels.size() != w * h * c) throw CodecError("an image whose " + std::to_string(im.pixels.size()) + " bytes are not its pixels");
  json j = {{"width", im.width}, {"height", im.height}, {"channels", im.channels}, {"stamp_s", im.stamp_s}, {"body", out.bodies.size()}};
  if (out.options.images == ImageEncoding::Raw) {
    j["encoding"] = "raw";
    out.bodies.push_back({im.pixels.data(), im.pixels.size(), out.keep});
    return j;
  }
  auto bytes = std::make_shared<std::vector<std::uint8_t>>();
  const bool png = out.options.images == ImageEncoding::Png;
  std::vector<int> params;
  if (!png) params = {cv::IMWRITE_JPEG_QUALITY, out.options.jpeg_quality};
  if (!cv::imencode(png ? ".png" : ".jpg", asMat(im), *bytes, params)) throw CodecError("the image could not be compressed");
  j["encoding"] = png ? "png" : "jpeg";
  out.bodies.push_back({bytes->data(), bytes->size(), bytes});
  return j;
}

Image imageIn(const json& j, const In& in) {
  const std::uint64_t w = count(j, "width"), h = count(j, "height"), c = count(j, "channels"), b = count(j, "body");
  if (const std::string why = imageProblem(w, h, c); !why.empty()) throw CodecError(why);
  if (b >= in.bodies.size()) throw CodecError("an image's body " + std::to_string(b) + " is missing");
  const Body& body = in.bodies[b];
  const std::string encoding = text(j, "encoding");
  const double stamp_s = number(j, "stamp_s");
  if (encoding == "raw") {
    if (body.size != w * h * c)
      throw CodecError("an image's " + std::to_string(body.size) + " bytes for " + std::to_string(w * h * c) + " pixels' worth");
    Image im(static_cast<int>(w), static_cast<int>(h), static_cast<int>(c));
    im.stamp_s = stamp_s;
    std::copy(body.data, body.data + body.size, im.pixels.begin());
    return im;
  }
  if (encoding != "png" && encoding != "jpeg") throw CodecError("an image encoded as '" + encoding + "' (raw, png or jpeg)");
  // OpenCV refuses a PNG or JPEG that claims over 2^30 pixels; one that claims fewer but more
  // than this image's is decoded, then refused.
  cv::Mat m;
  try {
    m = cv::imdecode(cv::Mat(1, static_cast<int>(body.size), CV_8U, const_cast<std::uint8_t*>(body.data)),
                     c == 1 ? cv::IMREAD_GRAYSCALE : cv::IMREAD_COLOR);
  } catch (const cv::Exception&) {
  }
  if (m.empty() || static_cast<std::uint64_t>(m.cols) != w || static_cast<std::uint64_t>(m.rows) != h)
    throw CodecError("an image's " + encoding + " body does not decode to it");
  return toImage(m, stamp_s);
}

// --- the types ----------------------------------------------------------------------------------

json pointsOut(const std::vector<StereoPoint>& points) {
  json a = json::array();
  for (const StereoPoint& p : points)
    a.push_back({{"name", p.name}, {"at", {vec<2>(p.at[0]), vec<2>(p.at[1])}}, {"valid", {p.valid[0], p.valid[1]}},
                 {"quality", {p.quality[0], p.quality[1]}}});
  return a;
}
std::vector<StereoPoint> pointsIn(const json& a) {
  if (!a.is_array()) throw CodecError("'points' is not a list");
  std::vector<StereoPoint> out;
  for (const json& j : a) {
    StereoPoint p;
    p.name = text(j, "name");
    const json &at = list(j, "at", 2), &valid = list(j, "valid", 2), &quality = list(j, "quality", 2);
    for (std::size_t i = 0; i < 2; ++i) {
      p.at[i] = vecOf<2>(at[i], "at");
      if (!valid[i].is_boolean() || !quality[i].is_number()) throw CodecError("a point's 'valid' or 'quality' is of the wrong kind");
      p.valid[i] = valid[i].get<bool>(), p.quality[i] = quality[i].get<double>();
    }
    out.push_back(std::move(p));
  }
  return out;
}

json jointsOut(const JointState& s) {
  return {{"position_rad", vec<3>(s.position_rad)}, {"velocity_rad_s", vec<3>(s.velocity_rad_s)}, {"grasping", s.grasping}};
}
void jointsIn(const json& j, JointState& s) {
  s.position_rad = vecAt<3>(j, "position_rad"), s.velocity_rad_s = vecAt<3>(j, "velocity_rad_s"), s.grasping = flag(j, "grasping");
}

json targetOut(const Target& t) {
  json place = nullptr;
  if (t.place)
    place = {{"object_feature", t.place->object_feature}, {"pad_feature", t.place->pad_feature},
             {"offset_m", vec<3>(t.place->offset_m)}, {"taught_px", optionalVec<4>(t.place->taught_px)}};
  return {{"phase", static_cast<int>(t.phase)}, {"phase_entered_frame", t.phase_entered_frame}, {"id", t.id},
          {"feature", t.feature}, {"image_px", optionalVec<4>(t.image_px)}, {"offset_m", vec<3>(t.offset_m)},
          {"reference_frame", t.reference_frame}, {"grip", static_cast<int>(t.grip)}, {"place", place}};
}
Target targetIn(const json& j) {
  Target t;
  t.phase = enumAt<TaskPhase>(j, "phase", static_cast<int>(std::size(kTaskPhaseNames)));
  t.phase_entered_frame = count(j, "phase_entered_frame"), t.id = count(j, "id");
  t.feature = text(j, "feature"), t.image_px = optionalVecAt<4>(j, "image_px"), t.offset_m = vecAt<3>(j, "offset_m");
  t.reference_frame = count(j, "reference_frame"), t.grip = enumAt<GripAction>(j, "grip", 3);
  if (const json& p = field(j, "place"); !p.is_null())
    t.place = PlaceGoal{text(p, "object_feature"), text(p, "pad_feature"), vecAt<3>(p, "offset_m"), optionalVecAt<4>(p, "taught_px")};
  return t;
}

json statusOut(const ControlStatus& s) {
  const RecentError& r = s.recent;
  return {{"target_id", s.target_id}, {"arrived", s.arrived}, {"error_px", s.error_px}, {"goal_px", optionalVec<4>(s.goal_px)},
          {"failure", s.failure},
          {"recent", {{"frames", r.frames}, {"mean_px", r.mean_px}, {"amplitude_px", r.amplitude_px}, {"drift_px", r.drift_px},
                      {"swings", r.swings}}}};
}
ControlStatus statusIn(const json& j) {
  ControlStatus s;
  s.target_id = count(j, "target_id"), s.arrived = flag(j, "arrived"), s.error_px = number(j, "error_px");
  s.goal_px = optionalVecAt<4>(j, "goal_px"), s.failure = text(j, "failure");
  const json& r = field(j, "recent");
  s.recent = {static_cast<int>(count(r, "frames")), number(r, "mean_px"), number(r, "amplitude_px"), number(r, "drift_px"),
              static_cast<int>(count(r, "swings"))};
  return s;
}

json truthOut(const GroundTruth& g) {
  json features = json::array();
  for (const FeatureTruth& f : g.features)
    features.push_back({{"name", f.name}, {"world_m", vec<3>(f.world_m)}, {"pixel", {vec<2>(f.pixel[0]), vec<2>(f.pixel[1])}},
                        {"visible", {f.visible[0], f.visible[1]}}});
  return {{"time_s", g.time_s}, {"joints_rad", vec<3>(g.joints_rad)}, {"features", features}};
}
GroundTruth truthIn(const json& j) {
  GroundTruth g;
  g.time_s = number(j, "time_s"), g.joints_rad = vecAt<3>(j, "joints_rad");
  for (const json& f : list(j, "features")) {
    FeatureTruth t;
    t.name = text(f, "name"), t.world_m = vecAt<3>(f, "world_m");
    const json &px = list(f, "pixel", 2), &visible = list(f, "visible", 2);
    for (std::size_t i = 0; i < 2; ++i) {
      t.pixel[i] = vecOf<2>(px[i], "pixel");
      if (!visible[i].is_boolean()) throw CodecError("'visible' holds a non-boolean");
      t.visible[i] = visible[i].get<bool>();
    }
    g.features.push_back(std::move(t));
  }
  return g;
}

json worldOut(const WorldPoints& w) {
  json a = json::array();
  for (const WorldPoint& p : w.points)
    a.push_back({{"name", p.name}, {"position_m", vec<3>(p.position_m)}, {"valid", p.valid}, {"quality", p.quality}});
  return a;
}
WorldPoints worldIn(const json& a) {
  if (!a.is_array()) throw CodecError("the points are not a list");
  WorldPoints w;
  for (const json& p : a) w.points.push_back({text(p, "name"), vecAt<3>(p, "position_m"), flag(p, "valid"), number(p, "quality")});
  return w;
}

json observationOut(const FingertipObservation& o) {
  json px = json::array();
  for (const auto& p : o.pixel_px) px.push_back(optionalVec<2>(p));
  return {{"pose", o.pose}, {"joints_rad", vec<3>(o.joints_rad)}, {"pixel_px", px}};
}
FingertipObservation observationIn(const json& j) {
  FingertipObservation o;
  o.pose = text(j, "pose"), o.joints_rad = vecAt<3>(j, "joints_rad");
  const json& px = list(j, "pixel_px", 2);
  for (std::size_t i = 0; i < 2; ++i)
    if (!px[i].is_null()) o.pixel_px[i] = vecOf<2>(px[i], "pixel_px");
  return o;
}

/// One type's two directions. `to` writes the value (its bodies into out); `from` reads it back.
struct TypeCodec {
  std::string_view name;
  json (*to)(const Packet&, Out&);
  Packet (*from)(const json&, const In&);
};

template <class T>
const T& the(const Packet& p) {
  return p.get<T>();
}

const std::vector<TypeCodec>& codecs() {
  static const std::vector<TypeCodec> all = {
      {"double", [](const Packet& p, Out&) { return json(the<double>(p)); },
       [](const json& j, const In&) { return j.is_number() ? Packet::of(j.get<double>()) : throw CodecError("the value is not a number"); }},
      {"int", [](const Packet& p, Out&) { return json(the<std::int64_t>(p)); },
       [](const json& j, const In&) { return j.is_number_integer() ? Packet::of(j.get<std::int64_t>()) : throw CodecError("the value is not an integer"); }},
      {"bool", [](const Packet& p, Out&) { return json(the<bool>(p)); },
       [](const json& j, const In&) { return j.is_boolean() ? Packet::of(j.get<bool>()) : throw CodecError("the value is not true or false"); }},
      {"string", [](const Packet& p, Out&) { return json(the<std::string>(p)); },
       [](const json& j, const In&) { return j.is_string() ? Packet::of(j.get<std::string>()) : throw CodecError("the value is not text"); }},
      {"double[]", [](const Packet& p, Out&) { return json(the<std::vector<double>>(p)); },
       [](const json& j, const In&) {
         if (!j.is_array() || !std::all_of(j.begin(), j.end(), [](const json& v) { return v.is_number(); }))
           throw CodecError("the value is not a list of numbers");
         return Packet::of(j.get<std::vector<double>>());
       }},
      {"image", [](const Packet& p, Out& o) { return o.keep = p.shared<Image>(), imageOut(the<Image>(p), o); },
       [](const json& j, const In& in) { return Packet::of(imageIn(j, in)); }},
      {"stereo_images",
       [](const Packet& p, Out& o) {
         const StereoImages& s = the<StereoImages>(p);
         o.keep = p.shared<StereoImages>();  // raw pixels are sent from the packet itself
         return json::array({imageOut(s.view[0], o), imageOut(s.view[1], o)});
       },
       [](const json& j, const In& in) {
         if (!j.is_array() || j.size() != 2) throw CodecError("a stereo pair is not two images");
         StereoImages s;
         s.view[0] = imageIn(j[0], in), s.view[1] = imageIn(j[1], in);
         return Packet::of(std::move(s));
       }},
      {"joint_state", [](const Packet& p, Out&) { return jointsOut(the<JointState>(p)); },
       [](const json& j, const In&) {
         JointState s;
         jointsIn(j, s);
         return Packet::of(s);
       }},
      {"truth.joint_state", [](const Packet& p, Out&) { return jointsOut(the<TrueJointState>(p)); },
       [](const json& j, const In&) {
         TrueJointState s;
         jointsIn(j, s);
         return Packet::of(s);
       }},
      {"joint_command",
       [](const Packet& p, Out&) {
         const JointCommand& c = the<JointCommand>(p);
         return json{{"mode", static_cast<int>(c.mode)}, {"value", vec<3>(c.value)}, {"grip", static_cast<int>(c.grip)}};
       },
       [](const json& j, const In&) {
         return Packet::of(JointCommand{enumAt<JointCommandMode>(j, "mode", 2), vecAt<3>(j, "value"), enumAt<GripAction>(j, "grip", 3)});
       }},
      {"pan_tilt_command",
       [](const Packet& p, Out&) {
         const PanTiltCommand& c = the<PanTiltCommand>(p);
         return json{{"pan_rad", {c.pan_rad[0], c.pan_rad[1]}}, {"tilt_rad", {c.tilt_rad[0], c.tilt_rad[1]}}};
       },
       [](const json& j, const In&) {
         PanTiltCommand c;
         const auto pan = vecAt<2>(j, "pan_rad"), tilt = vecAt<2>(j, "tilt_rad");
         c.pan_rad[0] = pan[0], c.pan_rad[1] = pan[1], c.tilt_rad[0] = tilt[0], c.tilt_rad[1] = tilt[1];
         return Packet::of(c);
       }},
      {"features.pixels", [](const Packet& p, Out&) { return pointsOut(the<PixelFeatures>(p).points); },
       [](const json& j, const In&) { return Packet::of(PixelFeatures{pointsIn(j)}); }},
      {"features.sensor", [](const Packet& p, Out&) { return pointsOut(the<SensorFeatures>(p).points); },
       [](const json& j, const In&) { return Packet::of(SensorFeatures{pointsIn(j)}); }},
      {"points.world", [](const Packet& p, Out&) { return worldOut(the<WorldPoints>(p)); },
       [](const json& j, const In&) { return Packet::of(worldIn(j)); }},
      {"truth.ground_truth", [](const Packet& p, Out&) { return truthOut(the<GroundTruth>(p)); },
       [](const json& j, const In&) { return Packet::of(truthIn(j)); }},
      {"target", [](const Packet& p, Out&) { return targetOut(the<Target>(p)); },
       [](const json& j, const In&) { return Packet::of(targetIn(j)); }},
      {"control_status", [](const Packet& p, Out&) { return statusOut(the<ControlStatus>(p)); },
       [](const json& j, const In&) { return Packet::of(statusIn(j)); }},
      {"fingertip_observation", [](const Packet& p, Out&) { return observationOut(the<FingertipObservation>(p)); },
       [](const json& j, const In&) { return Packet::of(observationIn(j)); }},
  };
  return all;
}

const TypeCodec* codecOf(std::string_view type) {
  for (const TypeCodec& c : codecs())
    if (c.name == type) return &c;
  return nullptr;
}

}  // namespace

ImageEncoding imageEncodingFrom(std::string_view name) {
  if (name == "raw") return ImageEncoding::Raw;
  if (name == "png") return ImageEncoding::Png;
  if (name == "jpeg") return ImageEncoding::Jpeg;
  throw std::invalid_argument("image encoding '" + std::string(name) + "' (raw, png or jpeg)");
}

const std::vector<std::string>& codecTypes() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> out;
    for (const TypeCodec& c : codecs()) out.emplace_back(c.name);
    return out;
  }();
  return names;
}

bool hasCodec(std::string_view type) { return codecOf(type) != nullptr; }

Encoded encode(const Stamped& s, const EncodeOptions& options) {
  const TypeCodec* codec = codecOf(s.packet.typeName());
  if (!codec) throw CodecError("no codec for packet type '" + std::string(s.packet.typeName()) + "'");
  Encoded e;
  Out out{options, nullptr, e.bodies};
  json header = {{"rhecs", kVersion}, {"type", codec->name}, {"frame", s.frame}, {"time_s", s.time_s}, {"value", codec->to(s.packet, out)}};
  if (s.sent_unix_ns != 0) header["sent_ns"] = s.sent_unix_ns;
  e.header = json::to_cbor(header);
  return e;
}

Stamped decode(const std::uint8_t* header, std::size_t header_size, const std::vector<Body>& bodies, std::string_view expected_type) {
  if (header_size > kMaxHeaderBytes) throw CodecError("a header of " + std::to_string(header_size) + " bytes (at most 1 MiB)");
  json h;
  try {
    NestingLimit limit;
    if (!json::sax_parse(header, header + header_size, &limit, json::input_format_t::cbor) && limit.depth > kMaxDepth)
      throw CodecError("not a packet (its header nests deeper than " + std::to_string(kMaxDepth) + " levels)");
    h = json::from_cbor(header, header + header_size);
  } catch (const json::exception& e) {
    throw CodecError(std::string("not a packet (its header is not CBOR: ") + e.what() + ")");
  }
  if (!h.is_object() || !h.contains("rhecs")) throw CodecError("not a packet of rhecs's (no 'rhecs' version)");
  if (!h["rhecs"].is_number_integer() || h["rhecs"].get<int>() != kVersion)
    throw CodecError("a packet of format version " + h["rhecs"].dump() + " (this rhecs reads " + std::to_string(kVersion) + ")");
  const std::string type = text(h, "type");
  if (!expected_type.empty() && type != expected_type)
    throw CodecError("a packet of type '" + type + "' where '" + std::string(expected_type) + "' is carried");
  const TypeCodec* codec = codecOf(type);
  if (!codec) throw CodecError("a packet of unknown type '" + type + "'");
  Stamped s;
  s.frame = count(h, "frame"), s.time_s = number(h, "time_s");
  if (h.contains("sent_ns")) {
    if (!h["sent_ns"].is_number_integer()) throw CodecError("its 'sent_ns' is not a whole number");
    s.sent_unix_ns = h["sent_ns"].get<std::int64_t>();
  }
  try {
    s.packet = codec->from(field(h, "value"), In{bodies});
  } catch (const CodecError& e) {
    throw CodecError("a malformed '" + type + "': " + e.what());
  } catch (const json::exception& e) {  // a value of the right kind but out of its C++ type's range
    throw CodecError("a malformed '" + type + "': " + e.what());
  } catch (const std::bad_alloc&) {
    throw CodecError("a '" + type + "' too large to hold");
  }
  return s;
}

}  // namespace rhecs::net
