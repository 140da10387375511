#include "stages/eval/report.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

namespace dage {
namespace {

std::string Base64(const std::vector<uchar>& in) {
  static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const uint32_t v = (in[i] << 16) | (in[i + 1] << 8) | in[i + 2];
    out += t[v >> 18]; out += t[(v >> 12) & 63]; out += t[(v >> 6) & 63]; out += t[v & 63];
  }
  if (i + 1 == in.size()) {
    const uint32_t v = in[i] << 16;
    out += t[v >> 18]; out += t[(v >> 12) & 63]; out += "==";
  } else if (i + 2 == in.size()) {
    const uint32_t v = (in[i] << 16) | (in[i + 1] << 8);
    out += t[v >> 18]; out += t[(v >> 12) & 63]; out += t[(v >> 6) & 63]; out += '=';
  }
  return out;
}

std::string PngDataUri(const cv::Mat& rgb) {
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  if (bgr.cols > 320) cv::resize(bgr, bgr, cv::Size(320, bgr.rows * 320 / bgr.cols), 0, 0, cv::INTER_AREA);
  std::vector<uchar> buf;
  cv::imencode(".png", bgr, buf);
  return "data:image/png;base64," + Base64(buf);
}

cv::Mat ColourDepth(const cv::Mat& d, double lo, double hi) {
  cv::Mat out(d.size(), CV_8UC3, cv::Scalar(0, 0, 0));
  for (int y = 0; y < d.rows; ++y)
    for (int x = 0; x < d.cols; ++x) {
      const float v = d.at<float>(y, x);
      if (v > 0 && std::isfinite(v)) out.at<cv::Vec3b>(y, x) = FalseColour((v - lo) / std::max(1e-9, hi - lo));
    }
  return out;
}

std::string Esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else o += c;
  }
  return o;
}

std::string TrajectorySvg(const std::vector<Eigen::Vector3d>& gt, const std::vector<Eigen::Vector3d>& est) {
  // Top view: the two axes along which the ground-truth centres spread most.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = -lo;
  for (const auto& p : gt) { lo = lo.cwiseMin(p); hi = hi.cwiseMax(p); }
  for (const auto& p : est) { lo = lo.cwiseMin(p); hi = hi.cwiseMax(p); }
  Eigen::Vector3d span = hi - lo;
  int a = 0, b = 1, c = 2;
  if (span(c) > span(b)) std::swap(b, c);
  if (span(b) > span(a)) std::swap(a, b);
  if (span(c) > span(b)) std::swap(b, c);
  const double W = 420, H = 320, m = 20;
  const double sx = (W - 2 * m) / std::max(1e-9, span(a)), sy = (H - 2 * m) / std::max(1e-9, span(b));
  const double s = std::min(sx, sy);
  auto X = [&](const Eigen::Vector3d& p) { return m + (p(a) - lo(a)) * s; };
  auto Y = [&](const Eigen::Vector3d& p) { return H - m - (p(b) - lo(b)) * s; };
  std::ostringstream o;
  o << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H << "' role='img' aria-label='trajectory'>";
  o << "<rect width='100%' height='100%' fill='#fafafa' stroke='#ccc'/>";
  auto poly = [&](const std::vector<Eigen::Vector3d>& pts, const char* col) {
    o << "<polyline fill='none' stroke='" << col << "' stroke-width='2' points='";
    for (const auto& p : pts) o << X(p) << "," << Y(p) << " ";
    o << "'/>";
    for (const auto& p : pts) o << "<circle cx='" << X(p) << "' cy='" << Y(p) << "' r='3' fill='" << col << "'/>";
  };
  poly(gt, "#2b7bb9");
  poly(est, "#d9534f");
  o << "<text x='10' y='15' font-size='12' fill='#2b7bb9'>ground truth</text><text x='100' y='15' font-size='12' fill='#d9534f'>estimate (aligned)</text></svg>";
  return o.str();
}

std::string BarsSvg(const std::vector<double>& v, const std::vector<std::string>& labels, const std::string& unit) {
  const double W = 420, H = 200, m = 30;
  const double mx = v.empty() ? 1 : std::max(1e-12, *std::max_element(v.begin(), v.end()));
  std::ostringstream o;
  o << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H << "' role='img' aria-label='per-frame'>";
  o << "<rect width='100%' height='100%' fill='#fafafa' stroke='#ccc'/>";
  const double bw = v.empty() ? 0 : (W - 2 * m) / v.size();
  for (size_t i = 0; i < v.size(); ++i) {
    const double h = (H - 2 * m) * v[i] / mx;
    o << "<rect x='" << m + i * bw << "' y='" << H - m - h << "' width='" << std::max(1.0, bw - 1) << "' height='" << h << "' fill='#5b9bd5'><title>"
      << Esc(i < labels.size() ? labels[i] : "") << ": " << v[i] << " " << unit << "</title></rect>";
  }
  o << "<text x='5' y='15' font-size='11'>max " << mx << " " << unit << "</text></svg>";
  return o.str();
}

std::string HistogramSvg(const std::vector<float>& d, const std::string& unit) {
  const int bins = 40;
  std::vector<float> s = d;
  std::sort(s.begin(), s.end());
  const double hi = s.empty() ? 1 : std::max(1e-12f, s[size_t(0.98 * (s.size() - 1))]);
  std::vector<double> h(bins, 0);
  for (float x : d) h[std::min(bins - 1, int(x / hi * bins))] += 1;
  std::vector<std::string> labels;
  for (int b = 0; b < bins; ++b) {
    std::ostringstream l;
    l << b * hi / bins << "-" << (b + 1) * hi / bins << " " << unit;
    labels.push_back(l.str());
  }
  return BarsSvg(h, labels, "points");
}

}  // namespace

cv::Vec3b FalseColour(double v) {
  v = std::clamp(v, 0.0, 1.0);
  // Piecewise-linear blue -> cyan -> green -> yellow -> red.
  const double r = std::clamp(1.5 - std::abs(4 * v - 3), 0.0, 1.0), g = std::clamp(1.5 - std::abs(4 * v - 2), 0.0, 1.0),
               b = std::clamp(1.5 - std::abs(4 * v - 1), 0.0, 1.0);
  return cv::Vec3b(uchar(255 * r), uchar(255 * g), uchar(255 * b));
}

std::string RenderHtmlReport(const ReportData& d) {
  std::ostringstream o;
  o << "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'><title>dage evaluation</title><style>"
       "body{font-family:sans-serif;margin:20px;color:#222}table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}"
       "th{text-align:left;background:#f0f0f0}.row{display:flex;gap:12px;flex-wrap:wrap}figure{margin:0}figcaption{font-size:12px}</style></head><body>";
  o << "<h1>dage evaluation</h1><p>Ground truth: " << Esc(d.summary.value("gt", "")) << "</p>";
  for (const char* sec : {"poses", "depth", "pointmaps", "cloud"}) {
    if (!d.summary.contains(sec)) continue;
    o << "<h2>" << sec << "</h2><table>";
    for (const auto& [k, v] : d.summary[sec].items())
      if (v.is_number() || v.is_string() || v.is_boolean()) o << "<tr><th>" << Esc(k) << "</th><td>" << Esc(v.dump()) << "</td></tr>";
    o << "</table>";
  }
  if (!d.gt_centres.empty()) {
    o << "<h2>Trajectory (top view)</h2>" << TrajectorySvg(d.gt_centres, d.est_centres);
    o << "<h2>Per-frame position error</h2>" << BarsSvg(d.position_errors, d.frame_names, "units");
    o << "<h2>Per-frame rotation error</h2>" << BarsSvg(d.rotation_errors, d.frame_names, "deg");
  }
  if (!d.accuracy_distances.empty()) o << "<h2>Cloud accuracy histogram</h2>" << HistogramSvg(d.accuracy_distances, "units");
  if (!d.frames.empty()) {
    o << "<h2>Frames</h2>";
    for (const auto& f : d.frames) {
      double lo = 1e30, hi = 0;
      for (int y = 0; y < f.gt_depth.rows; ++y)
        for (int x = 0; x < f.gt_depth.cols; ++x) {
          const float v = f.gt_depth.at<float>(y, x);
          if (v > 0) { lo = std::min(lo, double(v)); hi = std::max(hi, double(v)); }
        }
      if (hi <= lo) { lo = 0; hi = 1; }
      cv::Mat err(f.gt_depth.size(), CV_32F, cv::Scalar(0));
      for (int y = 0; y < err.rows; ++y)
        for (int x = 0; x < err.cols; ++x) {
          const float g = f.gt_depth.at<float>(y, x), p = f.pred_depth.at<float>(y, x);
          if (g > 0 && p > 0) err.at<float>(y, x) = std::abs(p - g) / g;
        }
      cv::Mat errc(err.size(), CV_8UC3, cv::Scalar(0, 0, 0));
      for (int y = 0; y < err.rows; ++y)
        for (int x = 0; x < err.cols; ++x)
          if (f.gt_depth.at<float>(y, x) > 0 && f.pred_depth.at<float>(y, x) > 0) errc.at<cv::Vec3b>(y, x) = FalseColour(err.at<float>(y, x) / 0.1);
      o << "<h3>" << Esc(f.name) << "</h3><div class='row'>";
      o << "<figure><img alt='image' src='" << PngDataUri(f.image) << "'><figcaption>image</figcaption></figure>";
      o << "<figure><img alt='predicted depth' src='" << PngDataUri(ColourDepth(f.pred_depth, lo, hi)) << "'><figcaption>predicted depth</figcaption></figure>";
      o << "<figure><img alt='ground-truth depth' src='" << PngDataUri(ColourDepth(f.gt_depth, lo, hi)) << "'><figcaption>ground-truth depth</figcaption></figure>";
      o << "<figure><img alt='error' src='" << PngDataUri(errc) << "'><figcaption>relative error (0-10 %)</figcaption></figure>";
      o << "</div>";
    }
  }
  o << "</body></html>\n";
  return o.str();
}

}  // namespace dage
