// Self-contained HTML report (inline SVG plots, base64 PNG images and an inline WebGL view; no
// external resources, so it opens offline).
#pragma once
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "scene/point_cloud.h"
#include "scene/pose.h"

namespace dage {

struct ReportFrame {
  std::string name;
  cv::Mat image;        // RGB
  cv::Mat pred_depth;   // CV_32F, aligned to GT scale; 0 = invalid
  cv::Mat gt_depth;     // CV_32F
};

struct ReportPrCurve {
  double tau = 0;
  std::vector<double> distance, precision, recall;  // shares in [0, 1]
};

struct ReportData {
  nlohmann::json summary;
  std::string units = "scene units";
  std::vector<Eigen::Vector3d> gt_centres, est_centres;  // aligned estimate
  std::vector<std::string> frame_names;
  std::vector<double> position_errors, rotation_errors;
  std::vector<float> accuracy_distances;     // fused cloud to the ground-truth surface
  double accuracy_threshold = 0;
  // Against a scan.
  std::vector<ReportPrCurve> pr_curves;
  std::vector<float> recon_to_scan, scan_to_recon;
  // 3D view: points with colours (by error when colour_max > 0).
  PointCloud view_cloud;
  double view_colour_max = 0;
  std::string view_caption;
  size_t view_points = 120000;
  std::vector<ReportFrame> frames;
  // A chunked core's graph (core/report.json "chunk_graph"), null when one pass; drawn over
  // chunk_centres (aligned to the ground truth when it has poses), frame indices beside them.
  nlohmann::json chunk_graph;
  std::vector<Eigen::Vector3d> chunk_centres;
  std::vector<int> chunk_centre_frames;
};

std::string RenderHtmlReport(const ReportData& d);
// Turbo-like false colour of v in [0, 1] (RGB).
cv::Vec3b FalseColour(double v);
// Sets each point's colour to FalseColour(distance / max): the report's and the error clouds' map.
void ColourByDistance(PointCloud& cloud, const std::vector<float>& distance, double max);

}  // namespace dage
