// The report's SVG plots.
#include "svg_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace imualign {

namespace {

std::string fmt(const char* f, double v) {
  char buf[48];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

// Ticks at 1, 2 or 5 times a power of ten, about `count` of them over [lo, hi].
std::vector<double> ticks(double lo, double hi, int count) {
  std::vector<double> t;
  if (!(hi > lo)) return t;
  const double raw = (hi - lo) / count;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  double step = p;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    step = m * p;
    if (step >= raw) break;
  }
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) t.push_back(std::abs(v) < 1e-12 * step ? 0.0 : v);
  return t;
}

std::string tick_label(double v, double step) {
  const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  char f[16];
  std::snprintf(f, sizeof f, "%%.%df", std::min(decimals, 6));
  return fmt(f, v);
}

// Indices to draw: every point where there are few, else the first, min and max of each column.
std::vector<std::size_t> decimate(const PlotSeries& s, double x0, double x1, std::size_t columns) {
  std::vector<std::size_t> keep;
  const std::size_t n = std::min(s.x.size(), s.y.size());
  std::size_t inside = 0;
  for (std::size_t i = 0; i < n; ++i) inside += s.x[i] >= x0 && s.x[i] <= x1 ? 1 : 0;
  if (inside <= 2 * columns) {
    for (std::size_t i = 0; i < n; ++i) {
      if (s.x[i] >= x0 && s.x[i] <= x1) keep.push_back(i);
    }
    return keep;
  }
  const double w = (x1 - x0) / static_cast<double>(columns);
  std::size_t i = 0;
  while (i < n && s.x[i] < x0) ++i;
  while (i < n && s.x[i] <= x1) {
    const auto column = static_cast<long>((s.x[i] - x0) / w);
    std::size_t lo = i, hi = i, first = i;
    bool broken = false;
    for (; i < n && s.x[i] <= x1 && static_cast<long>((s.x[i] - x0) / w) == column; ++i) {
      if (std::isnan(s.y[i])) {
        broken = true;
        continue;
      }
      if (std::isnan(s.y[lo]) || s.y[i] < s.y[lo]) lo = i;
      if (std::isnan(s.y[hi]) || s.y[i] > s.y[hi]) hi = i;
    }
    keep.push_back(first);
    if (lo < hi) {
      keep.push_back(lo);
      keep.push_back(hi);
    } else if (hi < lo) {
      keep.push_back(hi);
      keep.push_back(lo);
    }
    if (broken) keep.push_back(std::numeric_limits<std::size_t>::max());  // a break in the line
  }
  return keep;
}

}  // namespace

std::string html_escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string svg_plot(const Plot& p) {
  const double left = 58, right = 12, top = 24, bottom = 38;
  const double pw = p.width - left - right, ph = p.height - top - bottom;
  double x0 = p.x_min, x1 = p.x_max;
  double y0 = std::numeric_limits<double>::infinity(), y1 = -y0;
  const bool auto_x = !(x1 > x0);
  if (auto_x) {
    x0 = std::numeric_limits<double>::infinity();
    x1 = -x0;
  }
  for (const PlotSeries& s : p.series) {
    for (std::size_t i = 0; i < std::min(s.x.size(), s.y.size()); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      if (auto_x) {
        x0 = std::min(x0, s.x[i]);
        x1 = std::max(x1, s.x[i]);
      } else if (s.x[i] < x0 || s.x[i] > x1) {
        continue;
      }
      y0 = std::min(y0, s.y[i]);
      y1 = std::max(y1, s.y[i]);
    }
  }
  if (!std::isfinite(x0) || !(x1 > x0)) {
    x0 = 0.0;
    x1 = 1.0;
  }
  if (!std::isfinite(y0)) {
    y0 = -1.0;
    y1 = 1.0;
  }
  if (!(y1 > y0)) {
    y0 -= 0.5;
    y1 += 0.5;
  }
  const double pad = 0.05 * (y1 - y0);
  y0 -= pad;
  y1 += pad;
  auto X = [&](double x) { return left + (x - x0) / (x1 - x0) * pw; };
  auto Y = [&](double y) { return top + (y1 - y) / (y1 - y0) * ph; };

  std::string s = "<svg class=\"plot\" width=\"" + std::to_string(p.width) +
                  "\" height=\"" + std::to_string(p.height) + "\" viewBox=\"0 0 " + std::to_string(p.width) + " " +
                  std::to_string(p.height) + "\" role=\"img\" aria-label=\"" + html_escape(p.title) + "\">\n";
  s += "<text x=\"" + fmt("%.1f", left) + "\" y=\"15\" class=\"title\">" + html_escape(p.title) + "</text>\n";
  for (const auto& [a, b] : p.shaded_x) {
    const double xa = X(std::max(a, x0)), xb = X(std::min(b, x1));
    if (xb > xa) {
      s += "<rect class=\"shade\" x=\"" + fmt("%.1f", xa) + "\" y=\"" + fmt("%.1f", top) + "\" width=\"" +
           fmt("%.1f", std::max(xb - xa, 1.0)) + "\" height=\"" + fmt("%.1f", ph) + "\"/>\n";
    }
  }
  const std::vector<double> xt = ticks(x0, x1, 6), yt = ticks(y0, y1, 4);
  const double xstep = xt.size() > 1 ? xt[1] - xt[0] : 1.0, ystep = yt.size() > 1 ? yt[1] - yt[0] : 1.0;
  for (double v : yt) {
    s += "<line class=\"grid\" x1=\"" + fmt("%.1f", left) + "\" x2=\"" + fmt("%.1f", left + pw) + "\" y1=\"" + fmt("%.1f", Y(v)) +
         "\" y2=\"" + fmt("%.1f", Y(v)) + "\"/><text class=\"tick\" x=\"" + fmt("%.1f", left - 4) + "\" y=\"" +
         fmt("%.1f", Y(v) + 3) + "\" text-anchor=\"end\">" + tick_label(v, ystep) + "</text>\n";
  }
  for (double v : xt) {
    s += "<line class=\"grid\" y1=\"" + fmt("%.1f", top) + "\" y2=\"" + fmt("%.1f", top + ph) + "\" x1=\"" + fmt("%.1f", X(v)) +
         "\" x2=\"" + fmt("%.1f", X(v)) + "\"/><text class=\"tick\" y=\"" + fmt("%.1f", top + ph + 13) + "\" x=\"" +
         fmt("%.1f", X(v)) + "\" text-anchor=\"middle\">" + tick_label(v, xstep) + "</text>\n";
  }
  s += "<rect class=\"frame\" x=\"" + fmt("%.1f", left) + "\" y=\"" + fmt("%.1f", top) + "\" width=\"" + fmt("%.1f", pw) +
       "\" height=\"" + fmt("%.1f", ph) + "\"/>\n";
  s += "<text class=\"label\" x=\"" + fmt("%.1f", left + pw / 2) + "\" y=\"" + std::to_string(p.height - 4) +
       "\" text-anchor=\"middle\">" + html_escape(p.x_label) + "</text>\n";
  s += "<text class=\"label\" transform=\"translate(12," + fmt("%.1f", top + ph / 2) + ") rotate(-90)\" text-anchor=\"middle\">" +
       html_escape(p.y_label) + "</text>\n";
  s += "<g clip-path=\"none\">\n";
  const auto columns = static_cast<std::size_t>(std::max(1.0, std::min<double>(static_cast<double>(p.max_points) / 3.0, pw)));
  for (const PlotSeries& ser : p.series) {
    const std::vector<std::size_t> keep = decimate(ser, x0, x1, columns);
    if (ser.points) {
      s += "<g class=\"series\" fill=\"" + ser.color + "\">";
      for (std::size_t i : keep) {
        if (i == std::numeric_limits<std::size_t>::max() || !std::isfinite(ser.y[i])) continue;
        const double y = std::clamp(ser.y[i], y0, y1);
        s += "<circle cx=\"" + fmt("%.1f", X(ser.x[i])) + "\" cy=\"" + fmt("%.1f", Y(y)) + "\" r=\"" + fmt("%.1f", ser.width) + "\"/>";
      }
      s += "</g>\n";
      continue;
    }
    std::string d;
    bool pen = false;
    for (std::size_t i : keep) {
      if (i == std::numeric_limits<std::size_t>::max() || !std::isfinite(ser.y[i])) {
        pen = false;
        continue;
      }
      d += (pen ? "L" : "M") + fmt("%.1f", X(ser.x[i])) + " " + fmt("%.1f", Y(ser.y[i]));
      pen = true;
    }
    if (!d.empty()) {
      s += "<path class=\"series\" fill=\"none\" stroke=\"" + ser.color + "\" stroke-width=\"" + fmt("%.2f", ser.width) +
           "\" d=\"" + d + "\"/>\n";
    }
  }
  s += "</g>\n";
  for (double v : p.vertical_lines) {
    if (v < x0 || v > x1) continue;
    s += "<line class=\"marker\" x1=\"" + fmt("%.1f", X(v)) + "\" x2=\"" + fmt("%.1f", X(v)) + "\" y1=\"" + fmt("%.1f", top) +
         "\" y2=\"" + fmt("%.1f", top + ph) + "\"/>\n";
  }
  double lx = left + pw - 4;
  for (auto it = p.series.rbegin(); it != p.series.rend(); ++it) {
    if (it->label.empty()) continue;
    const double w = 7.0 * static_cast<double>(it->label.size()) + 18;
    lx -= w;
    s += "<rect x=\"" + fmt("%.1f", lx) + "\" y=\"" + fmt("%.1f", top + 4) + "\" width=\"10\" height=\"3\" fill=\"" + it->color +
         "\"/><text class=\"legend\" x=\"" + fmt("%.1f", lx + 13) + "\" y=\"" + fmt("%.1f", top + 9) + "\">" + html_escape(it->label) +
         "</text>\n";
  }
  s += "</svg>\n";
  return s;
}

}  // namespace imualign
