// SIFT keypoints and root-SIFT descriptors (OpenCV SIFT, L1-normalise, square root).
#pragma once
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "stages/core/classical/options.h"

namespace dage {

struct ImageFeatures {
  std::vector<Eigen::Vector2d> keypoints;  // pixels, OpenCV convention, original resolution
  std::vector<float> scales;               // keypoint size (pixels)
  cv::Mat descriptors;                     // N x 128 CV_32F, root-SIFT (unit L2 norm)
  std::vector<cv::Vec3b> colors;           // RGB at the keypoint
  double contrast_threshold = 0;           // the SIFT contrast threshold the adaptive detection ended at
};

// Systematic offset of OpenCV SIFT keypoint positions (pixels, both axes), removed by ExtractFeatures.
inline constexpr double kOpenCvSiftOffsetPx = 0.25;

ImageFeatures ExtractFeatures(const cv::Mat& rgb, const FeatureOptions& opt);

}  // namespace dage
