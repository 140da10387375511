// Small SVG charts for the HTML report: every plot has labelled axes with "nice" ticks and a
// legend; colour bars for every colour map. Text elements carry classes (tick, axis-label,
// legend) so a browser test can check them.
#pragma once
#include <string>
#include <vector>

namespace dage {

struct PlotSeries {
  std::string label;
  std::vector<double> x, y;
  std::string colour = "#1f77b4";
  bool line = true;
  std::string marker;   // "", "circle", "cross"
  std::string dash;     // SVG stroke-dasharray, "" for solid
};

struct PlotSpec {
  std::string title, x_label, y_label;
  double width = 460, height = 300;
  bool equal_aspect = false;            // trajectories: one unit is as long on both axes
  bool y_from_zero = true;
  std::vector<double> vertical_lines;   // dashed markers (a threshold)
  std::vector<std::pair<std::vector<double>, std::vector<double>>> segments;  // links (x0,y0,x1,y1)
  std::string segment_colour = "#999";
  double segment_width = 1;            // px
};

inline PlotSpec MakeSpec(std::string title, std::string x_label, std::string y_label) {
  PlotSpec s;
  s.title = std::move(title);
  s.x_label = std::move(x_label);
  s.y_label = std::move(y_label);
  return s;
}

std::string LinePlot(const PlotSpec& spec, const std::vector<PlotSeries>& series);
// Bars of counts over equal bins from 0 to x_max (a histogram).
std::string HistogramPlot(const PlotSpec& spec, const std::vector<float>& values, double x_max, int bins, const std::string& colour);
// Horizontal colour bar of FalseColour from lo to hi.
std::string ColourBar(double lo, double hi, const std::string& label, double width = 320);

// FalseColour(v) as an SVG colour ("#rrggbb"), v in [0, 1].
std::string FalseColourHex(double v);

// Rounded to `digits` significant digits, no trailing zeros ("0.00123", "12.3", "1.5e+06").
std::string FormatNumber(double v, int digits = 3);
// Ticks at 1, 2 or 5 times a power of ten covering [lo, hi].
std::vector<double> NiceTicks(double lo, double hi, int target = 5);

}  // namespace dage
