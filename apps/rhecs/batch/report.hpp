#pragma once
// `rhecs batch report DIR`: one self-contained HTML page of a batch's output folder, to read or
// send: the batch file as it was run, the summary table (sortable by any column), every plot
// (its SVG inline) and the runs that failed, each with its reason and the end of its log.
// Nothing outside the page is loaded: no script, style or font from anywhere.
#include <stdexcept>
#include <string>

namespace rhecs::app {

/// A folder that is not a batch's output (no batch.yaml or results.csv, or they are not one).
struct ReportInputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// The page for the batch output folder `dir`. Throws ReportInputError naming the file at fault.
std::string batchReportHtml(const std::string& dir);

/// Writes DIR/report.html (a temporary file, then renamed); returns its path.
std::string writeBatchReport(const std::string& dir);

}  // namespace rhecs::app
