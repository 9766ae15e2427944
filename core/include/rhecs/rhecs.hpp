#pragma once
// Everything a plugin author needs.
#include "rhecs/engine/config.hpp"
#include "rhecs/engine/contract.hpp"
#include "rhecs/engine/output_file.hpp"
#include "rhecs/engine/packet.hpp"
#include "rhecs/engine/parallel.hpp"
#include "rhecs/engine/plugin.hpp"
#include "rhecs/engine/registry.hpp"
#include "rhecs/engine/resource.hpp"
#include "rhecs/engine/stage.hpp"
