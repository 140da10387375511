// Matching that uses a first model: pairs of registered images that see enough of the same
// model points from similar directions, but were not verified (the global ratio test failed on
// the view change), are matched along the epipolar lines that the model's poses and intrinsics
// give. Far tighter than a two-view estimate, so tracks reach views two and three steps away
// around a ring, and a second mapper run holds the scale along it.
#pragma once
#include <opencv2/core.hpp>
#include <vector>

#include "stages/core/classical/features.h"
#include "stages/core/classical/matching.h"
#include "stages/core/classical/options.h"
#include "stages/core/classical/reconstruction.h"

namespace dage {

// Pairs (i < j) to add: not among `verified`, co-visible in the model, with at least
// opt.min_inliers guided matches. sizes: image size per image (for the co-visibility test).
std::vector<VerifiedPair> ModelGuidedPairs(const std::vector<ImageFeatures>& feats, const std::vector<cv::Size>& sizes, const SfmReconstruction& model,
                                           const std::vector<VerifiedPair>& verified, const MatchingOptions& opt);

}  // namespace dage
