#pragma once
// PNG plots of a batch's results (OpenCV drawing): per metric, a box plot over the variants; for
// a batch of exactly two axes, also a heat map of the metric's median over them.
#include <string>
#include <vector>

#include "batch/batch.hpp"

namespace rhecs::app {

/// Writes OUTPUT/METRIC.box.png (and OUTPUT/METRIC.heat.png for two axes); returns the files.
std::vector<std::string> writeBatchPlots(const BatchSpec& spec, const std::vector<BatchResult>& results);

}  // namespace rhecs::app
