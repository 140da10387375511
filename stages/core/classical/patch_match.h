// Multi-view PatchMatch stereo on the CPU (after Galliani's Gipuma and Schönberger's COLMAP MVS):
// per reference frame the best source frames, per-pixel plane hypotheses, red-black propagation,
// random refinement, bilaterally weighted NCC over the best sources, then a geometric
// consistency pass across frames. Fills points/confidence of every registered frame.
#pragma once
#include <vector>

#include "scene/frame.h"
#include "scene/prediction.h"
#include "stages/core/classical/options.h"

namespace dage {

struct DepthNormalMap {
  int width = 0, height = 0;
  std::vector<float> depth;    // z in the reference camera, 0 = invalid
  std::vector<float> normal;   // 3 per pixel, camera coordinates, facing the camera
  std::vector<float> cost;     // 1 - weighted NCC, aggregated over the best sources
  std::vector<int> sources;    // frame indices used
};

// Picks up to k source frames for ref by shared sparse tracks and triangulation angle
// (falls back to camera proximity when there are no tracks).
std::vector<int> SelectSourceFrames(const Prediction& pred, int ref, int k, double min_angle_deg);

// Runs PatchMatch for every registered frame and writes pred.frames[i].points/confidence
// (intrinsics rescaled to the depth-map resolution). Deterministic for a fixed seed.
void RunPatchMatch(const std::vector<Frame>& frames, const PatchMatchOptions& opt, Prediction& pred);

}  // namespace dage
