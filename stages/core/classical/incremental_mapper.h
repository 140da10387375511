// Incremental structure from motion: tracks from verified matches, best-connected initial pair,
// PnP registration of the next best image, triangulation with angle and reprojection checks,
// Ceres bundle adjustment, filtering and re-triangulation.
#pragma once
#include <string>
#include <vector>

#include "stages/core/classical/features.h"
#include "stages/core/classical/matching.h"
#include "stages/core/classical/options.h"
#include "stages/core/classical/reconstruction.h"

namespace dage {

struct MapperReport {
  int registered = 0;
  std::vector<int> unregistered;       // image indices left out
  double final_rmse_px = 0;
  int points = 0;
  double mean_track_length = 0;
};

// Chains verified matches into tracks (union-find); a track holding two keypoints of one image
// drops that image. Fills r.tracks and every image's kp_track (r.images/keypoints must be sized).
void BuildTracks(SfmReconstruction& r, const std::vector<VerifiedPair>& pairs);

// cameras: initial intrinsics (one per camera id), camera_of_image: camera id per image.
// Throws dage::Error for degenerate input (no initial pair, too few matches).
SfmReconstruction RunIncrementalMapper(const std::vector<ImageFeatures>& feats, const std::vector<VerifiedPair>& pairs,
                                       const std::vector<SfmCamera>& cameras, const std::vector<int>& camera_of_image,
                                       const MapperOptions& opt, const std::vector<std::string>& names, MapperReport* report);

}  // namespace dage
