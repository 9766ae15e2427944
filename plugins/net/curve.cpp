#include "curve.hpp"

#include "transport.hpp"

#include <sys/stat.h>

#include <chrono>
#include <filesystem>
#include <regex>
#include <vector>

#include "rhecs/engine/output_file.hpp"
#include "rhecs/text_file.hpp"

namespace rhecs::net {

namespace fs = std::filesystem;

namespace {

/// The Z85 key of `field` ("public-key" or "secret-key") in a key file's text, or empty.
std::string keyIn(const std::string& text, const std::string& field) {
  const std::regex line("(^|\\n)\\s*" + field + "\\s*=\\s*\"([0-9A-Za-z.\\-:+=^!/*?&<>()\\[\\]{}@%$#]{40})\"");
  std::smatch m;
  return std::regex_search(text, m, line) ? m[2].str() : std::string();
}

std::string fileText(const std::string& path) {
  const TextFile f = readTextFile(path, 64 * 1024);
  if (!f.ok()) throw KeyError("key file " + path + ": " + f.error);
  return f.text;
}

/// The 32 bytes of a Z85 key, or a KeyError naming the file.
void checkZ85(const std::string& z85, const std::string& path) {
  std::uint8_t bytes[32];
  if (z85.size() != 40 || !zmq_z85_decode(bytes, z85.c_str()))
    throw KeyError("key file " + path + ": its key is not 40 Z85 characters");
}

std::string certificate(const std::string& public_z85, const std::string& secret_z85) {
  std::string s = "#   ZeroMQ CURVE " + std::string(secret_z85.empty() ? "Public" : "**Secret**") +
                  " Certificate, written by rhecs\n" +
                  (secret_z85.empty() ? "#   Give it to the peers that are to let this one in.\n"
                                      : "#   DO NOT PROVIDE THIS FILE TO OTHER USERS nor change its permissions.\n") +
                  "\nmetadata\ncurve\n    public-key = \"" + public_z85 + "\"\n";
  if (!secret_z85.empty()) s += "    secret-key = \"" + secret_z85 + "\"\n";
  return s;
}

}  // namespace

KeyPair readSecretKeyFile(const std::string& path) {
  const std::string text = fileText(path);
  KeyPair k{keyIn(text, "public-key"), keyIn(text, "secret-key")};
  if (k.secret_z85.empty()) throw KeyError("key file " + path + ": no secret-key = \"...\" (a NAME.key_secret file is needed)");
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && (st.st_mode & 077) != 0)
    throw KeyError("key file " + path + ": others may read this secret key (mode " + std::to_string((st.st_mode >> 6) & 7) +
                   std::to_string((st.st_mode >> 3) & 7) + std::to_string(st.st_mode & 7) + "): chmod 600 it");
  checkZ85(k.secret_z85, path);
  char derived[41];
  if (zmq_curve_public(derived, k.secret_z85.c_str()) != 0) throw KeyError("key file " + path + ": its secret key is not one");
  if (!k.public_z85.empty() && k.public_z85 != derived)
    throw KeyError("key file " + path + ": its public-key is not the secret key's (the file was edited?)");
  k.public_z85 = derived;
  return k;
}

std::string readPublicKeyFile(const std::string& path) {
  const std::string key = keyIn(fileText(path), "public-key");
  if (key.empty()) throw KeyError("key file " + path + ": no public-key = \"...\"");
  checkZ85(key, path);
  return key;
}

std::set<std::string> readAllowedKeys(const std::string& folder) {
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) throw KeyError("the allowed keys' folder " + folder + " is not a folder");
  std::set<std::string> keys;
  for (const auto& e : fs::directory_iterator(folder))
    if (e.path().extension() == ".key") keys.insert(readPublicKeyFile(e.path().string()));
  if (keys.empty()) throw KeyError("the allowed keys' folder " + folder + " holds no NAME.key file: no subscriber could connect");
  return keys;
}

KeyPair writeNewKeyPair(const std::string& path) {
  char pub[41], sec[41];
  if (zmq_curve_keypair(pub, sec) != 0) throw KeyError("ZeroMQ made no CURVE key pair (is it built without libsodium?)");
  writeFileAtomically(path + ".key", certificate(pub, ""));
  writeFileAtomically(path + ".key_secret", certificate(pub, sec), 0600);  // the owner's alone from its first byte
  return {pub, sec};
}

void makeCurveServer(zmq::socket_t& socket, const KeyPair& keys) {
  socket.set(zmq::sockopt::curve_server, 1);
  socket.set(zmq::sockopt::curve_secretkey, keys.secret_z85);
  socket.set(zmq::sockopt::zap_domain, "rhecs");  // asks the ZAP handler even where it would not have to
}

void makeCurveClient(zmq::socket_t& socket, const KeyPair& keys, const std::string& server_public_z85) {
  socket.set(zmq::sockopt::curve_serverkey, server_public_z85);
  socket.set(zmq::sockopt::curve_publickey, keys.public_z85);
  socket.set(zmq::sockopt::curve_secretkey, keys.secret_z85);
}

ZapAuthenticator::ZapAuthenticator(zmq::context_t& context, std::set<std::string> allowed_z85)
    : socket_(context, zmq::socket_type::rep), keys_(std::move(allowed_z85)) {
  socket_.set(zmq::sockopt::linger, 0);
  socket_.bind("inproc://zeromq.zap.01");  // the address ZeroMQ asks (RFC 27)
  thread_ = std::thread([this] { serve(); });
}

ZapAuthenticator::~ZapAuthenticator() {
  stop_ = true;
  thread_.join();
}

void ZapAuthenticator::serve() {
  while (!stop_) {
    zmq::pollitem_t item{socket_.handle(), 0, ZMQ_POLLIN, 0};
    try {
      if (zmq::poll(&item, 1, std::chrono::milliseconds(100)) == 0) continue;  // to see stop_
      // The request: version, request id, domain, address, routing id, mechanism, credentials.
      const std::vector<zmq::message_t> parts = receiveMessage(socket_);
      bool ok = false;
      if (parts.size() >= 7 && parts[5].to_string() == "CURVE" && parts[6].size() == 32) {
        char z85[41];
        zmq_z85_encode(z85, parts[6].data<std::uint8_t>(), 32);
        ok = keys_.count(z85) > 0;
      }
      (ok ? allowed_ : refused_)++;
      const std::string id = parts.size() > 1 ? parts[1].to_string() : std::string();
      socket_.send(zmq::str_buffer("1.0"), zmq::send_flags::sndmore);
      socket_.send(zmq::buffer(id), zmq::send_flags::sndmore);
      socket_.send(zmq::buffer(std::string(ok ? "200" : "400")), zmq::send_flags::sndmore);
      socket_.send(zmq::buffer(std::string(ok ? "OK" : "this public key is not allowed")), zmq::send_flags::sndmore);
      socket_.send(zmq::str_buffer(""), zmq::send_flags::sndmore);  // user id
      socket_.send(zmq::str_buffer(""), zmq::send_flags::none);     // metadata
    } catch (const zmq::error_t& e) {  // EINTR, or the context ending: look at stop_ again
      if (e.num() == ETERM) return;
    }
  }
}

}  // namespace rhecs::net
