// The classical (weights-free) core: SIFT, matching, incremental SfM with Ceres BA, then
// multi-view PatchMatch stereo, filling the Prediction contract.
#pragma once
#include <array>
#include <map>
#include <string>
#include <vector>

#include "datasets/intrinsics_spec.h"
#include "scene/frame.h"
#include "scene/prediction.h"
#include "stages/core/classical/options.h"

namespace dage {

struct ClassicalReport {
  int registered = 0;
  std::vector<std::string> unregistered;
  double focal_initial = 0, focal_final = 0;
  std::vector<std::array<double, 4>> lens;  // per camera: k1, k2, p1, p2 as estimated (or given)
  double reprojection_rmse_px = 0;
  int points = 0;
  double mean_track_length = 0;
  double seconds_sparse = 0, seconds_dense = 0;
  std::map<std::string, int> features_per_image;
  int model_guided_pairs = 0;          // pairs the model-guided pass added (0 when it did not run or was dropped)
  int dense_units_reused = 0;          // per-frame PatchMatch maps read back from unit_dir
};

// known_intrinsics (may be null): fixed cameras, one for every frame or one per image.
// known_poses (may be null): camera-to-world per frame; the sparse model is then triangulated
// with them fixed instead of estimated (needs known_intrinsics).
// unit_dir (may be empty): scratch where the dense pass keeps each frame's maps as they finish,
// so a killed run resumes with the frames it had not done (see patch_match_units.h).
Prediction RunClassicalCore(const std::vector<Frame>& frames, const ClassicalOptions& opt, const KnownIntrinsics* known_intrinsics,
                            ClassicalReport* report, const std::vector<Pose>* known_poses = nullptr, const std::string& unit_dir = "");

}  // namespace dage
