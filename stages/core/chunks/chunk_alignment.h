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
  std::string method;       // "pointmaps", "tracks" (shared sparse observations) or "poses"
  int frames = 0;           // shared frames registered in both chunks
  int pairs = 0;            // point pairs used
  double rmse = 0;          // robust fit's weighted RMS residual, chunk a units
  double median_residual = 0;  // chunk a units
  double median_depth = 0;  // median depth of the pairs in chunk a (the residuals' yardstick)
  double inlier_share = 0;  // weighted share of pairs within the Huber threshold
  bool ok = false;
  std::string why;          // when not ok
  // The median residual relative to the median depth: how well the two chunks agree.
  double RelativeResidual() const { return median_depth > 0 ? median_residual / median_depth : 0.0; }
};

// Aligns chunk b onto chunk a over the frames both hold (by name). The pairs are, in order of
// preference: 3D points that both chunks observe at the same keypoint of a shared frame
// (weighted by the shorter track), the two pointmaps of each shared frame pixel by pixel
// (weights sqrt(c_a c_b), the least confident confidence_quantile left out), or the shared
// frames' poses (rotation mean, centre spread). The fit
// is Umeyama with Huber IRLS; with_scale false gives SE(3) for metric cores.
ChunkFit AlignChunks(const Prediction& a, const Prediction& b, const std::vector<std::string>& shared, bool with_scale, const ChunkOptions& options);

}  // namespace dage
