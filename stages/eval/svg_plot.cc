#include "stages/eval/svg_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "stages/eval/html_text.h"
#include "stages/eval/report.h"

namespace dage {
namespace {

std::string Hex(const cv::Vec3b& c) {
  char b[8];
  std::snprintf(b, sizeof b, "#%02x%02x%02x", c[0], c[1], c[2]);
  return b;
}

struct Frame {
  double x0, x1, y0, y1;         // data range
  double left, right, top, bottom;  // pixel box
  double X(double x) const { return left + (x - x0) / (x1 - x0) * (right - left); }
  double Y(double y) const { return bottom - (y - y0) / (y1 - y0) * (bottom - top); }
};

void Expand(double& lo, double& hi) {
  if (!(hi > lo)) {
    const double c = std::isfinite(lo) ? lo : 0, h = std::max(1e-9, std::abs(c) * 0.05 + 1e-9);
    lo = c - h;
    hi = c + h;
  }
}

std::string Axes(const Frame& f, const PlotSpec& spec, std::vector<double> xt, std::vector<double> yt) {
  std::ostringstream o;
  o << "<rect x='" << f.left << "' y='" << f.top << "' width='" << f.right - f.left << "' height='" << f.bottom - f.top
    << "' fill='#fff' stroke='#bbb'/>";
  for (double x : xt) {
    if (x < f.x0 - 1e-12 || x > f.x1 + 1e-12) continue;
    o << "<line x1='" << f.X(x) << "' y1='" << f.bottom << "' x2='" << f.X(x) << "' y2='" << f.top << "' stroke='#eee'/>";
    o << "<line x1='" << f.X(x) << "' y1='" << f.bottom << "' x2='" << f.X(x) << "' y2='" << f.bottom + 4 << "' stroke='#444'/>";
    o << "<text class='tick' x='" << f.X(x) << "' y='" << f.bottom + 16 << "' font-size='10' text-anchor='middle'>" << FormatNumber(x) << "</text>";
  }
  for (double y : yt) {
    if (y < f.y0 - 1e-12 || y > f.y1 + 1e-12) continue;
    o << "<line x1='" << f.left << "' y1='" << f.Y(y) << "' x2='" << f.right << "' y2='" << f.Y(y) << "' stroke='#eee'/>";
    o << "<line x1='" << f.left - 4 << "' y1='" << f.Y(y) << "' x2='" << f.left << "' y2='" << f.Y(y) << "' stroke='#444'/>";
    o << "<text class='tick' x='" << f.left - 6 << "' y='" << f.Y(y) + 3 << "' font-size='10' text-anchor='end'>" << FormatNumber(y) << "</text>";
  }
  o << "<line x1='" << f.left << "' y1='" << f.bottom << "' x2='" << f.right << "' y2='" << f.bottom << "' stroke='#444'/>";
  o << "<line x1='" << f.left << "' y1='" << f.bottom << "' x2='" << f.left << "' y2='" << f.top << "' stroke='#444'/>";
  o << "<text class='axis-label' x='" << (f.left + f.right) / 2 << "' y='" << spec.height - 6 << "' font-size='11' text-anchor='middle'>"
    << HtmlEscape(spec.x_label) << "</text>";
  o << "<text class='axis-label' transform='translate(12," << (f.top + f.bottom) / 2 << ") rotate(-90)' font-size='11' text-anchor='middle'>"
    << HtmlEscape(spec.y_label) << "</text>";
  o << "<text class='title' x='" << f.left << "' y='14' font-size='12' font-weight='bold'>" << HtmlEscape(spec.title) << "</text>";
  return o.str();
}

std::string Open(const PlotSpec& spec, const char* kind) {
  std::ostringstream o;
  o << "<svg class='plot' data-kind='" << kind << "' xmlns='http://www.w3.org/2000/svg' width='" << spec.width << "' height='" << spec.height
    << "' role='img' aria-label='" << HtmlEscape(spec.title) << "'>";
  return o.str();
}

}  // namespace

std::string FalseColourHex(double v) { return Hex(FalseColour(std::clamp(v, 0.0, 1.0))); }

std::string FormatNumber(double v, int digits) {
  if (!std::isfinite(v)) return v != v ? "n/a" : (v > 0 ? "inf" : "-inf");
  if (v == 0) return "0";
  char b[64];
  const double a = std::abs(v);
  if (a >= 1e6 || a < 1e-4) {
    std::snprintf(b, sizeof b, "%.*g", digits, v);
    return b;
  }
  const int mag = int(std::floor(std::log10(a)));
  const int decimals = std::max(0, digits - 1 - mag);
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  std::string s = b;
  if (s.find('.') != std::string::npos) {
    s.erase(s.find_last_not_of('0') + 1);
    if (s.back() == '.') s.pop_back();
  }
  return s == "-0" ? "0" : s;
}

std::vector<double> NiceTicks(double lo, double hi, int target) {
  std::vector<double> t;
  if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi)) return t;
  const double raw = (hi - lo) / std::max(1, target);
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  double step = p;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p >= raw) { step = m * p; break; }
  for (double x = std::ceil(lo / step - 1e-9) * step; x <= hi + step * 1e-9; x += step) t.push_back(std::abs(x) < step * 1e-9 ? 0 : x);
  return t;
}

std::string LinePlot(const PlotSpec& spec, const std::vector<PlotSeries>& series) {
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const auto& s : series)
    for (size_t i = 0; i < std::min(s.x.size(), s.y.size()); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      x0 = std::min(x0, s.x[i]); x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, s.y[i]); y1 = std::max(y1, s.y[i]);
    }
  for (double v : spec.vertical_lines) { x0 = std::min(x0, v); x1 = std::max(x1, v); }
  if (!std::isfinite(x0)) { x0 = 0; x1 = 1; y0 = 0; y1 = 1; }
  if (spec.y_from_zero && !spec.equal_aspect) y0 = std::min(0.0, y0);
  Expand(x0, x1);
  Expand(y0, y1);
  Frame f{x0, x1, y0, y1, 62, spec.width - 12, 24, spec.height - 58};
  if (spec.equal_aspect) {
    // Pad the shorter data range so one unit spans as many pixels on both axes.
    const double sx = (f.right - f.left) / (x1 - x0), sy = (f.bottom - f.top) / (y1 - y0), s = std::min(sx, sy);
    const double cx = (x0 + x1) / 2, cy = (y0 + y1) / 2, hx = (f.right - f.left) / s / 2, hy = (f.bottom - f.top) / s / 2;
    f.x0 = cx - hx; f.x1 = cx + hx; f.y0 = cy - hy; f.y1 = cy + hy;
  } else {
    const std::vector<double> yt = NiceTicks(y0, y1);
    if (!yt.empty()) { f.y0 = std::min(f.y0, yt.front()); f.y1 = std::max(f.y1, yt.back()); }
  }
  std::ostringstream o;
  o << Open(spec, "line") << Axes(f, spec, NiceTicks(f.x0, f.x1), NiceTicks(f.y0, f.y1));
  for (const auto& seg : spec.segments)
    o << "<line x1='" << f.X(seg.first[0]) << "' y1='" << f.Y(seg.first[1]) << "' x2='" << f.X(seg.second[0]) << "' y2='" << f.Y(seg.second[1])
      << "' stroke='" << spec.segment_colour << "' stroke-width='" << spec.segment_width << "'/>";
  for (double v : spec.vertical_lines)
    o << "<line x1='" << f.X(v) << "' y1='" << f.top << "' x2='" << f.X(v) << "' y2='" << f.bottom << "' stroke='#555' stroke-dasharray='4 3'/>";
  for (const auto& s : series) {
    const size_t n = std::min(s.x.size(), s.y.size());
    if (s.line && n > 1) {
      o << "<polyline class='series' fill='none' stroke='" << s.colour << "' stroke-width='1.6'" << (s.dash.empty() ? "" : " stroke-dasharray='" + s.dash + "'")
        << " points='";
      for (size_t i = 0; i < n; ++i) o << f.X(s.x[i]) << "," << f.Y(s.y[i]) << " ";
      o << "'/>";
    }
    for (size_t i = 0; i < n && !s.marker.empty(); ++i) {
      const double X = f.X(s.x[i]), Y = f.Y(s.y[i]);
      if (s.marker == "circle") o << "<circle cx='" << X << "' cy='" << Y << "' r='3.2' fill='none' stroke='" << s.colour << "' stroke-width='1.4'/>";
      else o << "<path d='M" << X - 3 << "," << Y - 3 << "L" << X + 3 << "," << Y + 3 << "M" << X - 3 << "," << Y + 3 << "L" << X + 3 << "," << Y - 3
             << "' stroke='" << s.colour << "' stroke-width='1.6'/>";
    }
  }
  // Legend, top right.
  double ly = f.top + 12;
  for (const auto& s : series) {
    if (s.label.empty()) continue;
    const double lx = f.right - 150;
    o << "<line x1='" << lx << "' y1='" << ly - 4 << "' x2='" << lx + 18 << "' y2='" << ly - 4 << "' stroke='" << s.colour << "' stroke-width='2'"
      << (s.dash.empty() ? "" : " stroke-dasharray='" + s.dash + "'") << "/>";
    o << "<text class='legend' x='" << lx + 22 << "' y='" << ly << "' font-size='10'>" << HtmlEscape(s.label) << "</text>";
    ly += 14;
  }
  o << "</svg>";
  return o.str();
}

std::string HistogramPlot(const PlotSpec& spec, const std::vector<float>& values, double x_max, int bins, const std::string& colour) {
  std::vector<double> h(bins, 0);
  size_t above = 0;
  for (float v : values) {
    if (!(v >= 0)) continue;
    if (v >= x_max) { ++above; continue; }
    h[std::min(bins - 1, int(v / x_max * bins))] += 1;
  }
  const double n = std::max<size_t>(1, values.size());
  double hmax = 0;
  for (auto& x : h) { x = 100.0 * x / n; hmax = std::max(hmax, x); }
  const std::vector<double> yt = NiceTicks(0, std::max(1e-9, hmax));
  Frame f{0, x_max, 0, yt.empty() ? std::max(1e-9, hmax) : std::max(hmax, yt.back()), 62, spec.width - 12, 24, spec.height - 58};
  std::ostringstream o;
  o << Open(spec, "histogram") << Axes(f, spec, NiceTicks(0, x_max), NiceTicks(0, f.y1));
  const double bw = (f.right - f.left) / bins;
  for (int b = 0; b < bins; ++b) {
    const double y = f.Y(h[b]);
    o << "<rect x='" << f.left + b * bw << "' y='" << y << "' width='" << std::max(0.5, bw - 0.8) << "' height='" << f.bottom - y << "' fill='" << colour
      << "'><title>" << FormatNumber(b * x_max / bins) << " to " << FormatNumber((b + 1) * x_max / bins) << ": " << FormatNumber(h[b]) << " %</title></rect>";
  }
  o << "<text class='legend' x='" << f.right - 4 << "' y='" << f.top + 12 << "' font-size='10' text-anchor='end'>" << FormatNumber(100.0 * above / n)
    << " % beyond the axis</text></svg>";
  return o.str();
}

std::string ColourBar(double lo, double hi, const std::string& label, double width) {
  static int id = 0;
  const std::string gid = "cb" + std::to_string(id++);
  std::ostringstream o;
  const double h = 46, bx = 22, bw = width - 44;  // room for the end ticks' labels
  o << "<svg class='colour-bar' xmlns='http://www.w3.org/2000/svg' width='" << width << "' height='" << h << "'><defs><linearGradient id='" << gid << "'>";
  for (int k = 0; k <= 10; ++k) o << "<stop offset='" << k * 10 << "%' stop-color='" << Hex(FalseColour(k / 10.0)) << "'/>";
  o << "</linearGradient></defs><rect x='" << bx << "' y='4' width='" << bw << "' height='12' fill='url(#" << gid << ")' stroke='#888'/>";
  Expand(lo, hi);
  for (double t : NiceTicks(lo, hi, 4)) {
    const double x = bx + (t - lo) / (hi - lo) * bw;
    o << "<line x1='" << x << "' y1='16' x2='" << x << "' y2='20' stroke='#444'/><text class='tick' x='" << x << "' y='30' font-size='10' text-anchor='middle'>"
      << FormatNumber(t) << "</text>";
  }
  o << "<text class='axis-label' x='" << width / 2 << "' y='43' font-size='10' text-anchor='middle'>" << HtmlEscape(label) << "</text></svg>";
  return o.str();
}

}  // namespace dage
