// Affine-covariant SIFT (VLFeat's covariant detector): DoG keypoints whose elliptical shape is
// adapted to the local second-moment matrix, with descriptors computed on the affine-normalised
// patch and optionally pooled over several domain sizes (DSP-SIFT). This is the extractor COLMAP
// runs for --SiftExtraction.estimate_affine_shape / domain_size_pooling: it matches views whose
// viewing directions differ by 40-60 degrees, where plain SIFT's descriptors no longer agree.
#pragma once
#include <opencv2/core.hpp>

#include "stages/core/classical/features.h"

namespace dage {

// gray: 8-bit single channel, already at the extraction size. Keypoints come back in OpenCV's
// pixel convention (pixel centres at integer coordinates) of gray; descriptors are root-SIFT.
// threshold_used receives the contrast threshold the adaptive detection ended at.
void ExtractCovariantSift(const cv::Mat& gray, const FeatureOptions& opt, std::vector<Eigen::Vector2d>* keypoints, std::vector<float>* sizes,
                          cv::Mat* descriptors, double* threshold_used);

}  // namespace dage
