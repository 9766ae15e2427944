#pragma once
// A batch's plots, drawn by gnuplot (Debian's gnuplot-nox): per metric, box plots of its values
// over the seeds, one panel per choice of the batch's first axis and the variants of the others
// named along each panel's axis; for a batch of exactly two axes, also a heat map of the median
// with both axes labelled and a colour bar. Each as PNG and SVG, and the gnuplot script that drew
// it (OUTPUT/METRIC.box.gp): its data is inline, so it can be restyled for a paper and rerun.
//
// Why gnuplot: a C program with no interpreter to carry, made for plots from data; its SVG
// writes every label as a <text> element (the tests read them back); and the script it runs is
// the plot's complete, editable description.
#include <string>
#include <vector>

#include "batch/batch.hpp"

namespace rhecs::app {

struct BatchPlots {
  std::vector<std::string> files;     ///< the PNG and SVG files written
  std::vector<std::string> problems;  ///< why a plot is missing (no gnuplot, or what it said)
};

/// The box plots' layout: panels (a choice of axis 0 each; one panel for a batch of under two
/// axes) and, in each, the variants of the other axes in order of appearance.
struct BoxPanels {
  std::string axis;                                  ///< the panels' axis ("" for one panel)
  std::vector<std::string> panels;                   ///< the axis's choices, in the batch's order
  std::vector<std::vector<std::string>> variants;    ///< per panel: the variant names along its axis
};
BoxPanels boxPanels(const BatchSpec& spec, const std::vector<BatchResult>& results);

/// The gnuplot script of a metric's box plots: run in the output folder, it writes NAME.png and
/// NAME.svg. Empty when no run measured the metric.
std::string boxPlotScript(const BatchSpec& spec, const std::vector<BatchResult>& results, std::size_t metric,
                          const std::string& name);
/// The gnuplot script of a two-axis batch's heat map of a metric's median; empty when no run
/// measured it or the batch has not exactly two axes.
std::string heatMapScript(const BatchSpec& spec, const std::vector<BatchResult>& results, std::size_t metric,
                          const std::string& name);

/// A metric's plots' file name, without the kind and extension (characters a file name may not
/// hold replaced by _).
std::string plotBaseName(const std::string& metric);

/// Writes OUTPUT/METRIC.box.{png,svg,gp} and, for two axes, OUTPUT/METRIC.heat.{png,svg,gp}.
/// Each image is drawn into a temporary name and renamed when gnuplot has succeeded, so a stop
/// leaves the last whole plot or none.
BatchPlots writeBatchPlots(const BatchSpec& spec, const std::vector<BatchResult>& results);

}  // namespace rhecs::app
