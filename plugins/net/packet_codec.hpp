#pragma once
// The packets of core's types as bytes, for a pipeline split across processes (issue 18): one
// message per packet, a header and the images' bodies apart, so that a transport can send the
// pixels without copying them into the header.
//
//   header   CBOR (RFC 8949, by nlohmann-json): { "rhecs": 1, "type": "stereo_images",
//            "frame": 41, "time_s": 0.683, "sent_ns": …, "value": {…} }, the value in the type's own
//            fields ("sent_ns", the sender's clock when it sent it, may be left out);
//            an image's pixels are not in it: its "body" is the index of a body that follows
//   bodies   per image, its pixels: raw rows, or a PNG or a JPEG (ImageEncoding)
//
// Decoding refuses what it does not understand with a CodecError naming why (not CBOR, not ours,
// another version, another type than the port's, a field missing or of the wrong kind, pixels
// that do not fit the image), never a crash: bytes from another program can reach a socket.
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "rhecs/engine/packet.hpp"

namespace rhecs::net {

enum class ImageEncoding { Raw, Png, Jpeg };
ImageEncoding imageEncodingFrom(std::string_view name);  ///< "raw", "png", "jpeg"; throws std::invalid_argument

/// Bytes that may belong to a packet still in use (raw pixels are not copied): `keep` holds it.
struct Body {
  const std::uint8_t* data = nullptr;
  std::size_t size = 0;
  std::shared_ptr<const void> keep;
};

struct Encoded {
  std::vector<std::uint8_t> header;
  std::vector<Body> bodies;
};

/// A packet and the frame it belongs to.
struct Stamped {
  std::uint64_t frame = 0;
  double time_s = 0;
  Packet packet;
  /// When it was sent, ns since 1970 by the sender's clock (0: not said): the receiver's
  /// transit time, where both clocks agree (one machine, or NTP/PTP).
  std::int64_t sent_unix_ns = 0;
};

class CodecError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct EncodeOptions {
  ImageEncoding images = ImageEncoding::Raw;
  int jpeg_quality = 90;
};

/// Every packet type the codec carries: all of core's (rhecs/engine/packet.hpp, rhecs/domain/).
const std::vector<std::string>& codecTypes();
bool hasCodec(std::string_view type);

/// Throws CodecError for a type without a codec.
Encoded encode(const Stamped& packet, const EncodeOptions& options = {});
/// The packet the header and bodies hold; `expected_type` (when not empty) is the only type
/// accepted. Throws CodecError saying what is wrong.
Stamped decode(const std::uint8_t* header, std::size_t header_size, const std::vector<Body>& bodies,
               std::string_view expected_type = {});

}  // namespace rhecs::net
