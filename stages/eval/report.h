// Self-contained HTML report (inline SVG plots and base64 PNG images, no external resources).
#pragma once
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "scene/pose.h"

namespace dage {

struct ReportFrame {
  std::string name;
  cv::Mat image;        // RGB
  cv::Mat pred_depth;   // CV_32F, aligned to GT scale; 0 = invalid
  cv::Mat gt_depth;     // CV_32F
};

struct ReportData {
  nlohmann::json summary;
  std::vector<Eigen::Vector3d> gt_centres, est_centres;  // aligned estimate
  std::vector<std::string> frame_names;
  std::vector<double> position_errors, rotation_errors;
  std::vector<float> accuracy_distances;
  std::vector<ReportFrame> frames;
};

std::string RenderHtmlReport(const ReportData& d);
// Turbo-like false colour of v in [0, 1] (RGB).
cv::Vec3b FalseColour(double v);

}  // namespace dage
