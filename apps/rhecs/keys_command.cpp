#include "keys_command.hpp"

#include <filesystem>
#include <iostream>

#include "curve.hpp"

namespace rhecs::app {

void addKeys(CLI::App& app, Help& help, KeysCommand& keys) {
  CLI::App* group = addCommand(app, "keys", "CURVE keys for a pipeline split across machines");
  help.usage(group, "rhecs keys create PATH");
  keys.create = addCommand(*group, "create", "write a new key pair: PATH.key and PATH.key_secret");
  help.usage(keys.create, "rhecs keys create PATH");
  keys.create->footer(R"(Writes a new CURVE key pair (ZeroMQ's, from libsodium): PATH.key, the public key, to give to
the other side, and PATH.key_secret (mode 0600), which stays on this machine. The files are
pyzmq's and CZMQ's certificates. A publisher names its own secret file (curve_secret_key) and a
folder of the subscribers' PATH.key files it lets in (curve_clients); a subscriber names its
own secret file and the publisher's PATH.key (curve_server_key). An existing pair is kept.
)");
  keys.create->add_option("PATH", keys.path, "the files' path without .key")->option_text("PATH");
}

int cmdKeysCreate(const KeysCommand& keys) {
  if (keys.path.empty()) return std::cerr << "rhecs: keys create needs a PATH ('rhecs keys create --help')\n", kBadInput;
  std::error_code ec;
  for (const char* suffix : {".key", ".key_secret"})
    if (std::filesystem::exists(keys.path + suffix, ec))
      return std::cerr << "rhecs: " << keys.path << suffix << " exists: kept (remove it to make a new pair)\n", kBadInput;
  try {
    const net::KeyPair pair = net::writeNewKeyPair(keys.path);
    std::cout << keys.path << ".key: public key " << pair.public_z85 << "\n" << keys.path << ".key_secret: its secret key (mode 0600)\n";
    return kOk;
  } catch (const std::exception& e) {
    std::cerr << "rhecs: " << e.what() << "\n";
    return kRunFailed;
  }
}

}  // namespace rhecs::app
