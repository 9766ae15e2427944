#include "endpoint.hpp"

#include <regex>

namespace rhecs::net {

Endpoint parseEndpoint(const std::string& text) {
  static const std::regex form(R"(^tcp://([A-Za-z0-9.\-]+|\*):(\d{1,5})$)");
  std::smatch m;
  if (!std::regex_match(text, m, form) || std::stoi(m[2].str()) < 1 || std::stoi(m[2].str()) > 65535)
    throw std::invalid_argument("'" + text + "' is not tcp://HOST:PORT (an address or name, or *, and a port 1-65535)");
  return {m[1].str(), std::stoi(m[2].str())};
}

}  // namespace rhecs::net
