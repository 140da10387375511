// The similarity that carries one chunk's coordinates into another's, from the frames they share.
#pragma once
#include <string>
#include <vector>

#include "fusion/alignment.h"
#include "scene/prediction.h"
#include "stages/core/chunks/chunk_options.h"

namespace dage {

struct ChunkFit {
  Sim3 b_to_a;              // x_a = b_to_a(x_b)
  std::string method;       // "tracks (poses, depth ratios)", "pointmaps" or "poses"
  int frames = 0;           // shared frames registered in both chunks
  int pairs = 0;            // point pairs used
  double rmse = 0;          // robust fit's weighted RMS residual, chunk a units
  double median_residual = 0;  // chunk a units
  double median_depth = 0;  // median depth of the pairs in chunk a (the residuals' yardstick)
  double inlier_share = 0;  // weighted share of pairs within the Huber threshold (tracks: depth ratios within it of the scale)
  bool ok = false;
  std::string why;          // when not ok
  // The median residual relative to the median depth: how well the two chunks agree.
  double RelativeResidual() const { return median_depth > 0 ? median_residual / median_depth : 0.0; }
};

// Aligns chunk b onto chunk a over the frames both hold (by name). In order of preference:
// - shared tracks (3D points both chunks observe at the same keypoint of a shared frame):
//   rotation and translation from the shared frames' poses, the scale as the median ratio of
//   each point's depths in the same frame of the two chunks, weighted by the square of its
//   narrower widest viewing angle ("tracks (poses, depth ratios)");
// - the two pointmaps of each shared frame pixel by pixel (weights sqrt(c_a c_b), the least
//   confident confidence_quantile left out), fitted by Umeyama with Huber IRLS;
// - the shared frames' poses alone (rotation mean, centre spread).
// with_scale false gives SE(3) for metric cores.
ChunkFit AlignChunks(const Prediction& a, const Prediction& b, const std::vector<std::string>& shared, bool with_scale, const ChunkOptions& options);

}  // namespace dage
