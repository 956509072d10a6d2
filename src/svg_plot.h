// A small SVG plotter for the HTML report: line and point series on shared axes with ticks, a
// legend, shaded spans and marked points; self-contained markup (no scripts, no external files).
#pragma once

#include <string>
#include <vector>

namespace imualign {

struct PlotSeries {
  std::string label;
  std::string color;            ///< CSS colour, e.g. "#1f77b4".
  std::vector<double> x, y;     ///< NaN breaks a line.
  bool points = false;          ///< Dots instead of a line.
  double width = 1.2;           ///< Line width or dot radius (px).
};

struct Plot {
  std::string title, x_label, y_label;
  std::vector<PlotSeries> series;
  std::vector<std::pair<double, double>> shaded_x;  ///< Spans of x to shade (gaps, missing data).
  std::vector<double> vertical_lines;               ///< x of dashed vertical markers (a peak).
  double x_min = 0.0, x_max = 0.0;                  ///< Equal: from the data.
  int width = 560, height = 220;
  /// At most this many points per series are drawn: min/max per column keeps spikes visible.
  std::size_t max_points = 1600;
};

/// The plot as an <svg> element (class "plot", one <path> or <circle> group per series).
std::string svg_plot(const Plot& plot);

/// Text escaped for HTML and SVG.
std::string html_escape(const std::string& text);

}  // namespace imualign
