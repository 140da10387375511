// The one-pass classical core as units of work in the core stage's work folder, so each can run
// in its own process (dage run-unit) and the stage's Run finds them done:
//   <work>/features/<i>.bin   frame i's SIFT features (features unit i)
//   <work>/pairs.bin          the candidate pairs (pairs unit: chosen from every frame's
//                             features, by retrieval beyond the exhaustive size)
//   <work>/matches/<b>.bin    the verified pairs of matching unit b: the b-th of `units`
//                             contiguous runs of the candidate pairs, in (i, j) order
//   <work>/sparse/   the sparse model (a prediction folder without maps) and its report.json,
//                    written by the mapping unit and swapped into place when complete
//   <work>/mvs/      PatchMatch's per-frame photometric and geometric maps (patch_match_units.h)
// Run and the units read the sparse model back from disk alike, so a model computed in another
// process gives the same dense maps as one computed in this one.
#pragma once
#include <string>
#include <vector>

#include "datasets/intrinsics_spec.h"
#include "scene/frame.h"
#include "scene/prediction.h"
#include "stages/core/classical/classical_core.h"

namespace dage {

// Features unit i: frame i's features, written to <work>/features.
void ClassicalFeaturesUnit(const Frame& frame, const ClassicalOptions& opt, const std::string& work_dir, int i);
// The pairs unit: the candidate pairs, from every frame's features unit.
void ClassicalPairsUnit(const std::vector<Frame>& frames, const ClassicalOptions& opt, const KnownIntrinsics* known_intrinsics,
                        const std::string& work_dir);
// Matching unit b of `units`: needs the pairs unit and the features units of its block's images.
void ClassicalMatchingUnit(const std::vector<Frame>& frames, const ClassicalOptions& opt, const KnownIntrinsics* known_intrinsics,
                           const std::string& work_dir, int b, int units);

// The mapping unit: reads the model from <work>/sparse when a finished one is there, else
// computes it, writes it there and reads it back. Each features and matching unit is read from
// its file when it is done and computed here (and written) when not; frames need their images
// only for features units that are missing. report gets the sparse half of ClassicalReport.
Prediction ClassicalSparseUnit(const std::vector<Frame>& frames, const ClassicalOptions& opt, const KnownIntrinsics* known_intrinsics,
                               const std::vector<Pose>* known_poses, const std::string& work_dir, int matching_units, ClassicalReport* report);
// The whole classical core (sparse, then dense) on some frames of a sequence, each frame's
// features read from <work>/features/<sequence_index>.bin when there and computed and written
// there when not: overlapping chunks of a long sequence extract a shared frame's features once.
Prediction ClassicalWithSharedFeatures(const std::vector<Frame>& frames, const std::vector<int>& sequence_index, const ClassicalOptions& opt,
                                       const KnownIntrinsics* known_intrinsics, const std::string& work_dir, ClassicalReport* report);
// The model a finished sparse unit left; fails naming the folder when it has not run.
Prediction ReadClassicalSparseUnit(const std::string& work_dir, ClassicalReport* report);
// Where the dense pass keeps its per-frame maps.
inline std::string ClassicalMvsUnitDir(const std::string& work_dir) { return work_dir + "/mvs"; }

}  // namespace dage
