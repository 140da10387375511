// Eval: poses (ATE, RPE), clouds (accuracy, completeness, normal consistency, F-score, chamfer),
// depth (AbsRel, delta) and pointmaps (Rel^p, delta^p) against ground truth, as
// eval/summary.json, eval/per_frame.csv, eval/error_cloud.ply and eval/report.html.
#pragma once
#include <nlohmann/json.hpp>
#include <string>

#include "datasets/ground_truth.h"
#include "scene/point_cloud.h"
#include "scene/prediction.h"
#include "stages/eval/eval_options.h"

namespace dage {

// chunk_graph: a chunked core's graph (core/report.json), summarised and drawn in the report.
nlohmann::json EvaluateAll(const std::vector<cv::Mat>& images, const Prediction& pred, const PointCloud* fused, const GroundTruth& gt,
                           const EvalOptions& opt, const std::string& out_dir, const nlohmann::json* chunk_graph = nullptr);

// Scores any point cloud or mesh file against opt.gt_scan (dage eval --cloud), writing
// summary.json, the error clouds and report.html into out_dir.
nlohmann::json EvaluateCloudFile(const std::string& cloud_path, const EvalOptions& opt, const std::string& out_dir);

}  // namespace dage
