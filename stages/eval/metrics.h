// Evaluation maths, independent of files: trajectory, depth, pointmap and cloud metrics.
#pragma once
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "fusion/alignment.h"
#include "scene/point_cloud.h"
#include "scene/pose.h"

namespace dage {

struct TrajectoryMetrics {
  Sim3 alignment;                     // estimate -> ground truth
  double ate_rmse = 0, ate_mean = 0, ate_median = 0;
  double rotation_error_mean_deg = 0, rotation_error_median_deg = 0;  // after the best orientation alignment
  double rpe_trans_consecutive = 0, rpe_rot_consecutive_deg = 0;  // RMSE over consecutive pairs
  double rpe_trans_all = 0, rpe_rot_all_deg = 0;                  // RMSE over all pairs
  std::vector<double> position_errors, rotation_errors_deg;       // per pose
};

// est and gt are corresponding camera-to-world poses. with_scale: Sim(3), else SE(3).
// RPE follows evo: E = (G_i^-1 G_j)^-1 (P_i^-1 P_j) with the estimate aligned first.
TrajectoryMetrics EvaluateTrajectory(const std::vector<Pose>& est, const std::vector<Pose>& gt, bool with_scale);

struct DepthMetrics {
  double abs_rel = 0, delta = 0, coverage = 0, scale = 1, shift = 0;
  size_t pixels = 0;
};

// pred and gt are pairs of CV_32F depth maps of the same size (0/NaN = invalid). One scale
// (least-squares-free: median of gt/pred) or scale + shift (least squares) for all of them.
DepthMetrics EvaluateDepth(const std::vector<cv::Mat>& pred, const std::vector<cv::Mat>& gt, bool with_shift, double delta_threshold);

struct PointmapMetrics {
  double rel = 0, delta = 0;
  size_t pixels = 0;
};
// MoGe-style Rel^p and delta^p of CV_32FC3 pointmaps with a per-frame scale (or scale + 3D shift).
PointmapMetrics EvaluatePointmaps(const std::vector<cv::Mat>& pred, const std::vector<cv::Mat>& gt, bool with_shift, double threshold);

struct CloudMetrics {
  double accuracy_mean = 0, accuracy_median = 0, completeness_mean = 0, completeness_median = 0;
  double chamfer = 0, normal_consistency = 0, precision = 0, recall = 0, fscore = 0, threshold = 0;
  std::vector<float> accuracy_distances;  // per predicted point
};
// Nearest-neighbour metrics between two clouds already in the same frame.
CloudMetrics EvaluateClouds(const PointCloud& pred, const PointCloud& gt, double fscore_threshold);

}  // namespace dage
