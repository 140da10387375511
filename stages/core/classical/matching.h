// Pair selection, descriptor matching (ratio test + mutual check) and geometric verification
// (five-point essential matrix when the focal is known, fundamental matrix otherwise).
#pragma once
#include <Eigen/Core>
#include <string>
#include <utility>
#include <vector>

#include "stages/core/classical/features.h"
#include "stages/core/classical/options.h"
#include "stages/core/classical/reconstruction.h"

namespace dage {

struct VerifiedPair {
  int i = -1, j = -1;
  std::vector<std::pair<int, int>> matches;  // keypoint indices (in i, in j), inliers only
  Eigen::Matrix3d F = Eigen::Matrix3d::Zero();  // fundamental matrix (pixels), x_j^T F x_i = 0
  int homography_inliers = 0;  // putative matches one homography explains; many = planar or pure rotation
};

// Matching along epipolar lines of a known F (x_b^T F x_a = 0, pixels): each keypoint is
// compared only with the other image's keypoints within max_error_px of its line (both ways),
// then the ratio and mutual tests run among those.
std::vector<std::pair<int, int>> GuidedMatches(const ImageFeatures& fa, const ImageFeatures& fb, const Eigen::Matrix3d& F, double max_error_px,
                                               double ratio);

// Features whose keypoints are where an ideal pinhole camera would see them (image i through
// cams[cam_of[i]] with its lens removed): two-view geometry (essential and fundamental matrices,
// epipolar lines) holds only there. Descriptors are shared, not copied.
std::vector<ImageFeatures> PinholeFeatures(const std::vector<ImageFeatures>& feats, const std::vector<SfmCamera>& cams, const std::vector<int>& cam_of);

// Whether n images are matched exhaustively (every pair) under these options.
bool IsExhaustive(const MatchingOptions& opt, int n);

// The pair selection the options choose for n images: exhaustive for small sets; "auto" takes a
// window plus loop candidates for a video (sequential_input) and image retrieval otherwise (an
// unordered collection: file names say nothing about overlap).
std::string MatchingModeFor(const MatchingOptions& opt, int n, bool sequential_input);
// Candidate pairs of that mode: all pairs; a sequential window plus each frame's most similar
// frames outside it; or each image's most similar images (vocabulary tree), N k pairs at most.
std::vector<std::pair<int, int>> SelectPairs(const std::vector<ImageFeatures>& feats, const MatchingOptions& opt, bool sequential_input = false);

// Matches and verifies the given pairs. K[i] is used when focal_known (five-point), otherwise
// the fundamental matrix is estimated. Runs in parallel over pairs.
std::vector<VerifiedPair> MatchAndVerify(const std::vector<ImageFeatures>& feats, const std::vector<std::pair<int, int>>& pairs,
                                         const std::vector<Eigen::Matrix3d>& K, bool focal_known, const MatchingOptions& opt);

// Self-calibration of one shared focal from fundamental matrices: the f whose essential matrices
// K^T F K come closest to two equal singular values (median over pairs). Returns 0 if undecided.
double EstimateFocalFromFundamentals(const std::vector<VerifiedPair>& pairs, double cx, double cy, double f_min, double f_max);

}  // namespace dage
