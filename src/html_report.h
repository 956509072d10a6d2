// `--report report.html`: one self-contained file (inline SVG and CSS; no scripts, no network) that
// shows whether a calibration is any good, and a methods paragraph to paste into a paper.
#pragma once

#include <limits>
#include <string>

#include "imualign/calibrate.h"
#include "imualign/io/load.h"
#include "imualign/series.h"
#include "report.h"

namespace imualign {

struct ReportInputs {
  const ImuSeries* imu = nullptr;
  /// The cluster's q_world_marker (for marker input: the cluster fit's), on the optical clock.
  const OrientationSeries* orientation = nullptr;
  const CalibrationResult* result = nullptr;
  const CalibrationOptions* options = nullptr;
  std::string imu_description, optical_description;  ///< What the readers said of the files.
  std::string optical_input;  ///< "4 markers (M1,...), least-squares cluster fit", or "orientation (quaternions)".
  Provenance provenance;      ///< Command line and inputs, for the methods paragraph.
  /// (s, optical clock) Start of the zoomed second; NaN: the second with the most rotation.
  double zoom_s = std::numeric_limits<double>::quiet_NaN();
};

/// What the optical data were, for the methods paragraph: "4 markers (M1,M2,M3,M4), a
/// least-squares cluster fit" (the paper's triad for Method::paper), or the quaternions.
std::string optical_input_description(const OpticalRecording& optical, Method method);

/// The report as HTML text. Calibrates each half of the recording once more (the half-split
/// consistency); otherwise reads the inputs only. Never throws for the data's sake.
std::string html_report(const ReportInputs& in);

/// The methods paragraph alone (plain text): method, citations, version, settings, estimates with
/// 1-sigma, residual, the data used.
std::string methods_paragraph(const ReportInputs& in);

}  // namespace imualign
