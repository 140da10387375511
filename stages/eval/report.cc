#include "stages/eval/report.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "stages/eval/chunk_graph_view.h"
#include "stages/eval/html_text.h"
#include "stages/eval/report_viewer.h"
#include "stages/eval/svg_plot.h"

namespace dage {
namespace {

const char* kGtColour = "#1f5fa8";
const char* kEstColour = "#d62728";

std::string PngDataUri(const cv::Mat& rgb) {
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  if (bgr.cols > 280) cv::resize(bgr, bgr, cv::Size(280, bgr.rows * 280 / bgr.cols), 0, 0, cv::INTER_AREA);  // four abreast
  std::vector<uchar> buf;
  cv::imencode(".png", bgr, buf);
  return "data:image/png;base64," + Base64(buf);
}

cv::Mat ColourMap(const cv::Mat& d, double lo, double hi, const cv::Mat& valid) {
  cv::Mat out(d.size(), CV_8UC3, cv::Scalar(0, 0, 0));
  for (int y = 0; y < d.rows; ++y)
    for (int x = 0; x < d.cols; ++x) {
      const float v = d.at<float>(y, x);
      if (valid.at<uchar>(y, x) && std::isfinite(v)) out.at<cv::Vec3b>(y, x) = FalseColour((v - lo) / std::max(1e-9, hi - lo));
    }
  return out;
}

// How a summary number is shown: L a length (scene units), P a share (shown in %), E a share of
// the extent (%), D degrees, C a count, R a plain ratio.
struct KeyInfo {
  const char* label;
  char kind;
};
const std::map<std::string, KeyInfo>& Keys() {
  static const std::map<std::string, KeyInfo> k = {
      {"registered", {"registered frames", 'C'}}, {"total", {"frames", 'C'}}, {"ate_rmse", {"ATE RMSE", 'L'}}, {"ate_mean", {"ATE mean", 'L'}},
      {"ate_median", {"ATE median", 'L'}}, {"ate_rmse_rel_extent", {"ATE RMSE / extent", 'E'}},
      {"rotation_error_mean_deg", {"rotation error, mean", 'D'}}, {"rotation_error_median_deg", {"rotation error, median", 'D'}},
      {"rpe_trans_consecutive", {"RPE translation, consecutive (RMSE)", 'L'}}, {"rpe_rot_consecutive_deg", {"RPE rotation, consecutive (RMSE)", 'D'}},
      {"rpe_trans_all", {"RPE translation, all pairs (RMSE)", 'L'}}, {"rpe_rot_all_deg", {"RPE rotation, all pairs (RMSE)", 'D'}},
      {"alignment_scale", {"Sim(3) alignment scale", 'R'}}, {"abs_rel", {"AbsRel (median scale)", 'R'}}, {"delta", {"delta < threshold", 'P'}},
      {"coverage", {"coverage of ground-truth pixels", 'P'}}, {"scale", {"median scale", 'R'}}, {"pixels", {"pixels compared", 'C'}},
      {"abs_rel_scale_shift", {"AbsRel (scale and shift)", 'R'}}, {"delta_scale_shift", {"delta (scale and shift)", 'P'}},
      {"rel", {"Rel^p (per-frame scale)", 'R'}}, {"rel_scale_shift", {"Rel^p (scale and shift)", 'R'}},
      {"accuracy_mean", {"accuracy, mean", 'L'}}, {"accuracy_median", {"accuracy, median", 'L'}}, {"completeness_mean", {"completeness, mean", 'L'}},
      {"completeness_median", {"completeness, median", 'L'}}, {"chamfer", {"chamfer distance", 'L'}}, {"normal_consistency", {"normal consistency", 'R'}},
      {"precision", {"precision", 'P'}}, {"recall", {"recall", 'P'}}, {"fscore", {"F-score", 'P'}}, {"fscore_threshold", {"F-score distance", 'L'}},
      {"accuracy_rel_extent", {"accuracy / extent", 'E'}}, {"completeness_rel_extent", {"completeness / extent", 'E'}},
      {"pred_points", {"reconstruction points", 'C'}}, {"gt_points", {"reference points", 'C'}}, {"reference", {"reference", 'T'}},
  };
  return k;
}

std::string Value(double v, char kind, const std::string& units) {
  switch (kind) {
    case 'L': return FormatNumber(v) + " " + units;
    case 'P': case 'E': return FormatNumber(100 * v) + " %";
    case 'D': return FormatNumber(v) + " deg";
    case 'C': return FormatNumber(v, 12);
    default: return FormatNumber(v, 4);
  }
}

std::string Table(const nlohmann::json& sec, const std::string& units) {
  std::ostringstream o;
  o << "<table class='numbers'>";
  for (const auto& [k, v] : sec.items()) {
    auto it = Keys().find(k);
    const std::string label = it != Keys().end() ? it->second.label : k;
    std::string text;
    if (v.is_number()) text = Value(v.get<double>(), it != Keys().end() ? it->second.kind : 'R', units);
    else if (v.is_string()) text = v.get<std::string>();
    else if (v.is_boolean()) text = v.get<bool>() ? "yes" : "no";
    else continue;
    o << "<tr><th>" << HtmlEscape(label) << "</th><td>" << HtmlEscape(text) << "</td></tr>";
  }
  o << "</table>";
  return o.str();
}

struct Card {
  std::string title, value, detail;
};

std::vector<Card> Headline(const ReportData& d) {
  const auto& s = d.summary;
  std::vector<Card> c;
  if (s.contains("poses")) {
    const auto& p = s["poses"];
    c.push_back({"registered frames", FormatNumber(p.value("registered", 0.0), 12) + " / " + FormatNumber(p.value("total", 0.0), 12), ""});
    if (p.contains("ate_rmse"))
      c.push_back({"camera position error (ATE RMSE)", FormatNumber(p["ate_rmse"].get<double>()) + " " + d.units,
                   FormatNumber(100 * p.value("ate_rmse_rel_extent", 0.0)) + " % of the extent, after " + s["protocol"].value("pose_alignment", "")});
    if (p.contains("rotation_error_mean_deg"))
      c.push_back({"rotation error (mean)", FormatNumber(p["rotation_error_mean_deg"].get<double>()) + " deg",
                   "median " + FormatNumber(p.value("rotation_error_median_deg", 0.0)) + " deg"});
  }
  if (s.contains("scan") && s["scan"].contains("tanks_and_temples")) {
    const auto& t = s["scan"]["tanks_and_temples"][0];
    c.push_back({"F-score against the scan", FormatNumber(100 * t["fscore"].get<double>()) + " %",
                 "Tanks and Temples, tau = " + FormatNumber(t["tau"].get<double>()) + " " + d.units + "; precision " +
                     FormatNumber(100 * t["precision"].get<double>()) + " %, recall " + FormatNumber(100 * t["recall"].get<double>()) + " %"});
  }
  if (s.contains("scan") && s["scan"].contains("dtu")) {
    const auto& t = s["scan"]["dtu"];
    c.push_back({"accuracy / completeness (DTU)", FormatNumber(t["accuracy"].get<double>()) + " / " + FormatNumber(t["completeness"].get<double>()) + " " + d.units,
                 "overall " + FormatNumber(t["overall"].get<double>()) + " " + d.units + ", DTU protocol"});
  }
  if (s.contains("cloud")) {
    const auto& t = s["cloud"];
    c.push_back({"accuracy / completeness (mean)", FormatNumber(t["accuracy_mean"].get<double>()) + " / " + FormatNumber(t["completeness_mean"].get<double>()) + " " + d.units,
                 "nearest-neighbour distances to the " + t.value("reference", std::string("reference")) + "; F-score " +
                     FormatNumber(100 * t["fscore"].get<double>()) + " % at " + FormatNumber(t["fscore_threshold"].get<double>()) + " " + d.units});
  }
  if (s.contains("depth"))
    c.push_back({"depth AbsRel", FormatNumber(s["depth"]["abs_rel"].get<double>()),
                 "coverage " + FormatNumber(100 * s["depth"]["coverage"].get<double>()) + " %, delta " + FormatNumber(100 * s["depth"]["delta"].get<double>()) + " %"});
  return c;
}

// Top (two widest axes) and side (widest and narrowest) views of the trajectories.
std::string TrajectoryViews(const ReportData& d) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = -lo;
  for (const auto& p : d.gt_centres) { lo = lo.cwiseMin(p); hi = hi.cwiseMax(p); }
  const Eigen::Vector3d span = hi - lo;
  int order[3] = {0, 1, 2};
  std::sort(order, order + 3, [&](int a, int b) { return span(a) > span(b); });
  const char* names[3] = {"x", "y", "z"};
  std::string out;
  for (int view = 0; view < 2; ++view) {
    const int a = order[0], b = view == 0 ? order[1] : order[2];
    PlotSeries g{"ground truth", {}, {}, kGtColour, true, "circle", ""}, e{"estimate (aligned)", {}, {}, kEstColour, true, "cross", "5 3"};
    PlotSpec spec;
    spec.title = view == 0 ? "Trajectory, top view" : "Trajectory, side view";
    spec.x_label = std::string(names[a]) + " (" + d.units + ")";
    spec.y_label = std::string(names[b]) + " (" + d.units + ")";
    spec.equal_aspect = true;
    spec.width = 440;
    spec.height = 360;
    for (size_t i = 0; i < d.gt_centres.size(); ++i) {
      g.x.push_back(d.gt_centres[i](a));
      g.y.push_back(d.gt_centres[i](b));
      e.x.push_back(d.est_centres[i](a));
      e.y.push_back(d.est_centres[i](b));
      spec.segments.push_back({{g.x.back(), g.y.back()}, {e.x.back(), e.y.back()}});
    }
    out += LinePlot(spec, {g, e});
  }
  return out;
}

std::string FramesSection(const ReportData& d) {
  std::ostringstream o;
  for (const auto& f : d.frames) {
    double lo = 1e30, hi = 0;
    cv::Mat gvalid(f.gt_depth.size(), CV_8U, cv::Scalar(0)), both(f.gt_depth.size(), CV_8U, cv::Scalar(0)), pvalid = both.clone();
    cv::Mat err(f.gt_depth.size(), CV_32F, cv::Scalar(0));
    for (int y = 0; y < f.gt_depth.rows; ++y)
      for (int x = 0; x < f.gt_depth.cols; ++x) {
        const float g = f.gt_depth.at<float>(y, x), p = f.pred_depth.at<float>(y, x);
        if (g > 0) { lo = std::min(lo, double(g)); hi = std::max(hi, double(g)); gvalid.at<uchar>(y, x) = 1; }
        if (p > 0) pvalid.at<uchar>(y, x) = 1;
        if (g > 0 && p > 0) { both.at<uchar>(y, x) = 1; err.at<float>(y, x) = std::abs(p - g) / g; }
      }
    if (hi <= lo) { lo = 0; hi = 1; }
    o << "<h3>" << HtmlEscape(f.name) << "</h3><div class='row'>";
    o << "<figure><img alt='image' src='" << PngDataUri(f.image) << "'><figcaption>image</figcaption></figure>";
    o << "<figure><img alt='predicted depth' src='" << PngDataUri(ColourMap(f.pred_depth, lo, hi, pvalid)) << "'><figcaption>predicted depth (black: none)</figcaption></figure>";
    o << "<figure><img alt='ground-truth depth' src='" << PngDataUri(ColourMap(f.gt_depth, lo, hi, gvalid)) << "'><figcaption>ground-truth depth</figcaption></figure>";
    o << "<figure><img alt='relative depth error' src='" << PngDataUri(ColourMap(err, 0, 0.1, both)) << "'><figcaption>relative depth error</figcaption></figure>";
    o << "</div><div class='row'>" << ColourBar(lo, hi, "depth (" + d.units + ")") << ColourBar(0, 10, "relative depth error (%)") << "</div>";
  }
  return o.str();
}

}  // namespace

cv::Vec3b FalseColour(double v) {
  v = std::clamp(v, 0.0, 1.0);
  // Piecewise-linear blue -> cyan -> green -> yellow -> red.
  const double r = std::clamp(1.5 - std::abs(4 * v - 3), 0.0, 1.0), g = std::clamp(1.5 - std::abs(4 * v - 2), 0.0, 1.0),
               b = std::clamp(1.5 - std::abs(4 * v - 1), 0.0, 1.0);
  return cv::Vec3b(uchar(255 * r), uchar(255 * g), uchar(255 * b));
}

void ColourByDistance(PointCloud& cloud, const std::vector<float>& distance, double max) {
  cloud.colors.resize(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) {
    const cv::Vec3b c = FalseColour(distance[i] / max);
    cloud.colors[i] = {c[0], c[1], c[2]};
  }
}

std::string RenderHtmlReport(const ReportData& d) {
  std::ostringstream o;
  o << "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'><title>dage evaluation</title>" << ErrorHookScript() << "<style>"
       "body{font-family:system-ui,sans-serif;margin:24px;color:#222;max-width:1400px}h1{margin-bottom:4px}.sub{color:#666;margin-top:0}"
       "table{border-collapse:collapse;margin:6px 0}td,th{border:1px solid #ddd;padding:3px 10px}th{text-align:left;background:#f5f5f5;font-weight:normal}"
       "td{text-align:right;font-variant-numeric:tabular-nums}.row{display:flex;gap:14px;flex-wrap:wrap;align-items:flex-start}figure{margin:0}"
       "figcaption{font-size:12px;color:#555}.cards{display:flex;gap:12px;flex-wrap:wrap}.card{border:1px solid #ddd;border-radius:6px;padding:10px 14px;"
       "min-width:200px;background:#fafafa}.card .t{font-size:12px;color:#555}.card .v{font-size:22px;font-weight:600;margin:2px 0}.card .d{font-size:11px;color:#666;max-width:320px}"
       "canvas.viewer{border:1px solid #ccc;max-width:100%;cursor:grab}.note{color:#666;font-size:12px}#js-errors{color:#b00;white-space:pre}"
       "details{margin-top:16px}</style></head><body>";
  const auto text = [&](const nlohmann::json& j, const char* key) { return j.contains(key) && j[key].is_string() ? j[key].get<std::string>() : std::string("none"); };
  o << "<h1>dage evaluation</h1><p class='sub'>";
  if (d.summary.contains("cloud_file")) o << "Cloud: " << HtmlEscape(text(d.summary, "cloud_file")) << " &middot; ";
  o << "ground truth: " << HtmlEscape(text(d.summary, "gt"));
  if (d.summary.contains("scan")) o << " &middot; scan: " << HtmlEscape(text(d.summary["scan"], "file"));
  o << " &middot; lengths in " << HtmlEscape(d.units) << "</p><div id='js-errors'></div>";
  o << "<section id='headline'><div class='cards'>";
  for (const Card& c : Headline(d))
    o << "<div class='card'><div class='t'>" << HtmlEscape(c.title) << "</div><div class='v'>" << HtmlEscape(c.value) << "</div><div class='d'>" << HtmlEscape(c.detail) << "</div></div>";
  o << "</div></section>";

  if (!d.view_cloud.points.empty()) {
    o << "<h2>3D view</h2><p class='note'>" << HtmlEscape(d.view_caption) << " &middot; drag to orbit, wheel to zoom, double-click to reset</p>";
    o << CloudViewerHtml(d.view_cloud, d.view_points, "cloud-view");
    if (d.view_colour_max > 0) o << "<div>" << ColourBar(0, d.view_colour_max, "distance to the reference (" + d.units + ")", 420) << "</div>";
  }
  if (!d.gt_centres.empty()) {
    o << "<h2>Camera trajectory</h2><p class='note'>Grey lines join each ground-truth centre to its estimate.</p><div class='row'>" << TrajectoryViews(d) << "</div>";
    std::vector<double> idx;
    for (size_t i = 0; i < d.position_errors.size(); ++i) idx.push_back(double(i));
    const PlotSpec pe = MakeSpec("Position error per frame", "registered frame (index)", "position error (" + d.units + ")");
    const PlotSpec re = MakeSpec("Rotation error per frame", "registered frame (index)", "rotation error (deg)");
    o << "<div class='row'>" << LinePlot(pe, {{"after alignment", idx, d.position_errors, kEstColour, true, "circle", ""}})
      << LinePlot(re, {{"after alignment", idx, d.rotation_errors, kEstColour, true, "circle", ""}}) << "</div>";
  }
  if (d.chunk_graph.is_object() && !d.chunk_centres.empty())
    o << ChunkGraphSection(d.chunk_graph, MakeChunkGraphView(d.chunk_graph, d.chunk_centre_frames), d.chunk_centres, d.units);
  if (d.summary.contains("scan")) {
    const auto& sc = d.summary["scan"];
    o << "<h2>Against the scan</h2><p class='note'>Alignment: " << HtmlEscape(sc["alignment"].value("initial", std::string(""))) << ", refined by "
      << HtmlEscape(sc["alignment"].value("refinement", std::string("")))
      << (sc["alignment"].value("refinement_kept", true) ? "" : " (discarded: it lowered the F-score at 2 tau)") << "; scale "
      << FormatNumber(sc["alignment"].value("scale", 1.0), 5) << ".</p>";
    if (sc.contains("tanks_and_temples")) {
      o << "<table class='numbers'><tr><th>Tanks and Temples: tau</th><th>precision</th><th>recall</th><th>F-score</th><th>points (recon / scan)</th></tr>";
      for (const auto& t : sc["tanks_and_temples"])
        o << "<tr><td>" << FormatNumber(t["tau"].get<double>()) << " " << HtmlEscape(d.units) << "</td><td>" << FormatNumber(100 * t["precision"].get<double>())
          << " %</td><td>" << FormatNumber(100 * t["recall"].get<double>()) << " %</td><td>" << FormatNumber(100 * t["fscore"].get<double>()) << " %</td><td>"
          << t["recon_points"].get<size_t>() << " / " << t["scan_points"].get<size_t>() << "</td></tr>";
      o << "</table>";
    }
    if (sc.contains("eth3d")) {
      o << "<table class='numbers'><tr><th>ETH3D-style: tolerance</th><th>accuracy</th><th>completeness</th><th>F1</th></tr>";
      for (const auto& t : sc["eth3d"])
        o << "<tr><td>" << FormatNumber(t["tolerance"].get<double>()) << " " << HtmlEscape(d.units) << "</td><td>" << FormatNumber(100 * t["accuracy"].get<double>())
          << " %</td><td>" << FormatNumber(100 * t["completeness"].get<double>()) << " %</td><td>" << FormatNumber(100 * t["f1"].get<double>()) << " %</td></tr>";
      o << "</table>";
    }
    if (sc.contains("dtu")) {
      const auto& t = sc["dtu"];
      o << "<table class='numbers'><tr><th>DTU</th><th>accuracy</th><th>completeness</th><th>overall</th><th>spacing / cut-off</th></tr><tr><td>mean distance</td><td>"
        << FormatNumber(t["accuracy"].get<double>()) << " " << HtmlEscape(d.units) << "</td><td>" << FormatNumber(t["completeness"].get<double>()) << " " << HtmlEscape(d.units)
        << "</td><td>" << FormatNumber(t["overall"].get<double>()) << " " << HtmlEscape(d.units) << "</td><td>" << FormatNumber(t["spacing"].get<double>()) << " / "
        << FormatNumber(t["max_distance"].get<double>()) << " " << HtmlEscape(d.units) << "</td></tr></table>";
    }
    o << "<div class='row'>";
    for (const auto& c : d.pr_curves) {
      PlotSpec spec = MakeSpec("Precision and recall, tau = " + FormatNumber(c.tau) + " " + d.units, "distance threshold (" + d.units + ")", "share of points (%)");
      spec.vertical_lines = {c.tau};
      std::vector<double> p, r;
      for (double v : c.precision) p.push_back(100 * v);
      for (double v : c.recall) r.push_back(100 * v);
      o << LinePlot(spec, {{"precision (reconstruction)", c.distance, p, kEstColour, true, "", ""}, {"recall (scan)", c.distance, r, kGtColour, true, "", "5 3"}});
      break;  // the first tau's curve; the others are in the table
    }
    const double xmax = d.pr_curves.empty() ? 1 : 3 * d.pr_curves[0].tau;
    o << HistogramPlot(MakeSpec("Reconstruction to scan", "distance (" + d.units + ")", "share of reconstruction points (%)"), d.recon_to_scan, xmax, 40, kEstColour);
    o << HistogramPlot(MakeSpec("Scan to reconstruction", "distance (" + d.units + ")", "share of scan points (%)"), d.scan_to_recon, xmax, 40, kGtColour);
    o << "</div><p class='note'>Error clouds: eval/recon_error.ply and eval/scan_error.ply (scalar field \"distance\", colours as the 3D view).</p>";
  }
  if (!d.accuracy_distances.empty()) {
    const double xmax = d.accuracy_threshold > 0 ? 4 * d.accuracy_threshold : 1;
    o << "<h2>Fused cloud against the ground-truth surface</h2>"
      << HistogramPlot(MakeSpec("Accuracy distances", "distance to the reference (" + d.units + ")", "share of points (%)"), d.accuracy_distances, xmax, 40, kEstColour);
  }
  if (!d.frames.empty()) o << "<h2>Frames</h2>" << FramesSection(d);
  o << "<details><summary>All numbers</summary>";
  for (const char* sec : {"poses", "depth", "pointmaps", "cloud"}) {
    if (!d.summary.contains(sec)) continue;
    o << "<h3>" << sec << "</h3>" << Table(d.summary[sec], d.units);
  }
  o << "<h3>protocol</h3>" << Table(d.summary.value("protocol", nlohmann::json::object()), d.units) << "</details>";
  o << "<script>document.documentElement.setAttribute('data-ready','1');</script></body></html>\n";
  return o.str();
}

}  // namespace dage
