// What the two SIFT extractors share: OpenCV's (features.cc) and VLFeat's affine-covariant one
// (covariant_features.cc).
#pragma once
#include <algorithm>
#include <cmath>
#include <cstddef>

#include "stages/core/classical/options.h"

namespace dage {

// Adaptive detection: the contrast threshold is absolute (intensity units), so a dark or
// low-contrast image (machine-vision grey, a matte object) yields few keypoints at the default.
// It is halved until min_features_per_megapixel are found or min_contrast_threshold is reached.
// The target grows with the image area (a 640x480 image needs fewer than a 12 MP one).
// detect(threshold) runs the detector and returns its keypoint count; its last call is at the
// threshold returned.
template <class Detect>
double DetectAdaptively(const FeatureOptions& opt, size_t pixels, Detect&& detect) {
  const double target = std::min(opt.min_features_per_megapixel * double(pixels) * 1e-6, 0.5 * opt.max_features);
  double threshold = opt.contrast_threshold;
  while (double(detect(threshold)) < target && threshold * 0.5 >= opt.min_contrast_threshold * (1 - 1e-9)) threshold *= 0.5;
  return threshold;
}

// Root-SIFT of one 128-value descriptor: L1-normalised, square root (unit L2 norm).
template <class T>
void RootSift(const T* src, float* dst) {
  double l1 = 0;
  for (int k = 0; k < 128; ++k) l1 += std::abs(src[k]);
  l1 = std::max(l1, 1e-12);
  for (int k = 0; k < 128; ++k) dst[k] = float(std::sqrt(std::abs(src[k]) / l1));
}

}  // namespace dage
