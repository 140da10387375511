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
#include "stages/core/classical/patch_match.h"
#include "stages/core/classical/features.h"
#include "stages/core/classical/matching.h"
#include "stages/core/classical/options.h"
#include "stages/core/classical/reconstruction.h"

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
  bool covariant_features = false;     // the tracks come from affine-covariant DSP-SIFT (option or retry)
  int dense_units_reused = 0;          // per-frame PatchMatch maps read back from unit_dir
  int sparse_units_reused = 0;         // features and matching units read back (core stage's work folder)
};

// known_intrinsics (may be null): fixed cameras, one for every frame or one per image.
// known_poses (may be null): camera-to-world per frame; the sparse model is then triangulated
// with them fixed instead of estimated (needs known_intrinsics).
// unit_dir (may be empty): scratch where the dense pass keeps each frame's maps as they finish,
// so a killed run resumes with the frames it had not done (see patch_match_units.h).
// The two halves of RunClassicalCore, for a caller that keeps the sparse model between them
// (the core stage's per-unit runs): features, matching and mapping; then the dense pass (nothing
// when opt.dense is off), which fills pred's maps, or with `only` computes that one per-frame
// unit into unit_dir and leaves pred's maps alone. Returns the per-frame units read back.
// The cameras the frames start with (one per ingest camera, focal from the given intrinsics,
// EXIF or a default) and the pairs to match: what every matching unit and the mapping need
// alike. Cheap next to matching itself; the same for the same frames, options and features.
struct ClassicalMatchingPlan {
  std::vector<SfmCamera> cams;
  std::vector<int> cam_of;
  bool focal_known = false, per_frame_camera = false, lens_known = false;
  std::vector<Eigen::Matrix3d> K;
  std::vector<std::pair<int, int>> pairs;
  // The features matching sees (keypoints undistorted when a lens is known).
  std::vector<ImageFeatures> MatchingFeatures(const std::vector<ImageFeatures>& feats) const;
  // Matches and verifies some of the pairs: each pair's result does not depend on the others,
  // so blocks of pairs matched apart give, in pair order, what all of them matched at once give.
  std::vector<VerifiedPair> Match(const std::vector<ImageFeatures>& matching_features, const std::vector<std::pair<int, int>>& some_pairs,
                                  const MatchingOptions& opt) const;
};
// given_pairs (may be null): the candidate pairs, chosen earlier from every frame's features
// (then feats is not read and may hold only some frames' features).
ClassicalMatchingPlan PlanClassicalMatching(const std::vector<Frame>& frames, const ClassicalOptions& opt, const KnownIntrinsics* known_intrinsics,
                                            const std::vector<ImageFeatures>& feats, const std::vector<std::pair<int, int>>* given_pairs = nullptr);

// Features, the matching plan made from them and its verified pairs (in pair order), computed
// elsewhere (the core stage's units).
struct ClassicalSparseInputs {
  std::vector<ImageFeatures> features;
  ClassicalMatchingPlan plan;
  std::vector<VerifiedPair> verified;
};

// inputs (may be null): used instead of extracting, planning and matching here; moved from.
Prediction RunClassicalSparse(const std::vector<Frame>& frames, const ClassicalOptions& opt, const KnownIntrinsics* known_intrinsics,
                              ClassicalReport* report, const std::vector<Pose>* known_poses = nullptr, ClassicalSparseInputs* inputs = nullptr);
int RunClassicalDense(const std::vector<Frame>& frames, const ClassicalOptions& opt, Prediction& pred, ClassicalReport* report,
                      const std::string& unit_dir, const PatchMatchUnit* only = nullptr);

Prediction RunClassicalCore(const std::vector<Frame>& frames, const ClassicalOptions& opt, const KnownIntrinsics* known_intrinsics,
                            ClassicalReport* report, const std::vector<Pose>* known_poses = nullptr, const std::string& unit_dir = "");

}  // namespace dage
