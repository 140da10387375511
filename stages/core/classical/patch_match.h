// Multi-view PatchMatch stereo on the CPU (after Galliani's Gipuma and Schönberger's COLMAP MVS):
// per reference frame the best source frames, per-pixel plane hypotheses (random, plus the sparse
// points the frame sees), red-black propagation, random refinement, bilaterally weighted NCC over
// the best sources (photometric pass); then a geometric pass that re-optimises every map with the
// forward-backward reprojection error through its sources' photometric maps added to the cost
// (COLMAP's geom_consistency); then a consistency vote across frames and a speckle filter.
// Fills points/confidence of every registered frame.
#pragma once
#include <string>
#include <vector>

#include "scene/frame.h"
#include "scene/prediction.h"
#include "stages/core/classical/options.h"

// Lets benchmarks built against earlier versions of this header leave the prior cases out.
#define DAGE_PATCH_MATCH_DEPTH_PRIORS 1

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

// Drops connected regions of a pointmap (4-neighbours whose z agree within rel, relative) that are
// smaller than max_area pixels: confidence set to 0, points to NaN.
void RemoveDepthSpeckles(cv::Mat& points, cv::Mat& confidence, int max_area, double rel);

// Runs PatchMatch for every registered frame and writes pred.frames[i].points/confidence
// (intrinsics rescaled to the depth-map resolution). Deterministic for a fixed seed.
// depth_priors: per frame a CV_32F depth in any scale and resolution (0 = unknown; empty = none),
// aligned to the sparse points, used as the coarsest level's start and to narrow the depth range.
// unit_dir (may be empty): where each frame's photometric and geometric maps are kept as they
// finish (see patch_match_units.h), so a killed run recomputes only the frames it had not done.
// Returns how many of those per-frame units were read back instead of computed.
// One per-frame unit of the dense pass, for a worker that computes only that map (into
// unit_dir) and nothing else: a geometric unit reads the photometric maps of its frame and its
// sources from unit_dir and fails naming the one that is missing.
struct PatchMatchUnit {
  bool geometric = false;
  int frame = 0;
};
// The frames whose images a unit needs, from the sparse model alone: its frame and that frame's
// sources; for a geometric unit also the sources' sources (the fingerprints of the photometric
// maps it reads name their sources' images). Every registered frame when only is null or
// depth priors are given (their common scale comes from all frames).
std::vector<char> PatchMatchFramesNeeded(const Prediction& pred, const PatchMatchOptions& opt, const PatchMatchUnit* only, bool with_priors);
// only (may be null): compute that unit alone; pred's maps are then left untouched, and frames
// that unit does not need (PatchMatchFramesNeeded) may come without their images.
int RunPatchMatch(const std::vector<Frame>& frames, const PatchMatchOptions& opt, Prediction& pred,
                  const std::vector<cv::Mat>& depth_priors = {}, const std::string& unit_dir = "", const PatchMatchUnit* only = nullptr);

}  // namespace dage
