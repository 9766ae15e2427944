#pragma once
// `rhecs keys create PATH`: a CURVE key pair for a pipeline split across machines (net.publish,
// net.subscribe): PATH.key (the public key, to give to the peers) and PATH.key_secret (mode 0600).
#include <string>

#include "cli.hpp"

namespace rhecs::app {

struct KeysCommand {
  CLI::App* create = nullptr;
  std::string path;
};
void addKeys(CLI::App& app, Help& help, KeysCommand& keys);
int cmdKeysCreate(const KeysCommand& keys);

}  // namespace rhecs::app
