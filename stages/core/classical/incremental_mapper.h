// Incremental structure from motion: tracks from verified matches, best-connected initial pair,
// PnP registration of the next best image, triangulation with angle and reprojection checks,
// Ceres bundle adjustment, filtering and re-triangulation.
#pragma once
#include <string>
#include <vector>

#include "stages/core/classical/bundle_adjustment.h"
#include "stages/core/classical/features.h"
#include "stages/core/classical/matching.h"
#include "stages/core/classical/options.h"
#include "stages/core/classical/reconstruction.h"
#include "scene/pose.h"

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

// The incremental mapper, step by step (RunIncrementalMapper drives it): initialise from the best
// pair, then repeatedly pick the next images, register one by PnP, triangulate and adjust; a
// relative-pose rescue when no image has enough 2D-3D correspondences; a final adjustment.
class IncrementalMapper {
 public:
  // cameras: initial intrinsics (one per camera id), camera_of_image: camera id per image.
  // Builds the tracks; throws dage::Error when no pair was matched.
  IncrementalMapper(const std::vector<ImageFeatures>& feats, const std::vector<VerifiedPair>& pairs, const std::vector<SfmCamera>& cameras,
                    const std::vector<int>& camera_of_image, const MapperOptions& opt, const std::vector<std::string>& names);
  // Two-view model from the best-connected pair with enough parallax (throws when none has);
  // pairs with both images marked in `covered` (an earlier model's) are passed over.
  void InitializeFromBestPair(const std::vector<char>& covered = {});
  // Starts from an earlier model of the same images instead of an initial pair: its poses,
  // registrations and intrinsics, the points triangulated anew from this mapper's tracks (more
  // pairs than the model was made from), then a global adjustment.
  void InitializeFromModel(const SfmReconstruction& model);
  // Unregistered images with enough 2D-3D correspondences, most first.
  std::vector<int> NextImages() const;
  // PnP RANSAC + refinement; false (and one more failure counted) when it does not hold.
  bool RegisterImage(int image);
  // Registers one image from a two-view relative pose with a registered one; false when none can.
  bool RescueFromRelativePose();
  // After a registration: triangulate, global bundle adjustment when due, filter.
  void TriangulateAndAdjust();
  // Final rounds of bundle adjustment (principal point when asked and plausible).
  BundleReport FinalAdjust();
  void LogUnregistered() const;
  MapperReport Report(const BundleReport& final_bundle) const;
  const SfmReconstruction& Reconstruction() const { return r_; }
  SfmReconstruction TakeReconstruction() { return std::move(r_); }

 private:
  BundleOptions Bundle() const;  // bundle_ with the lens freed once enough images are registered
  void DropUnsupportedLens();    // back to no lens when it does not lower the reprojection error

  SfmReconstruction r_;
  const std::vector<VerifiedPair>& pairs_;
  MapperOptions opt_;
  std::vector<std::string> names_;
  int n_ = 0;
  std::vector<int> failures_;
  int since_global_ = 0;
  int retries_left_ = 0;
  bool lens_held_ = false;  // the lens was dropped: it stays at zero  // how often failed images may still be retried after a global adjustment
  BundleOptions bundle_;
};

// Runs the mapper to completion. Throws dage::Error for degenerate input (no initial pair, too
// few matches).
SfmReconstruction RunIncrementalMapper(const std::vector<ImageFeatures>& feats, const std::vector<VerifiedPair>& pairs,
                                       const std::vector<SfmCamera>& cameras, const std::vector<int>& camera_of_image,
                                       const MapperOptions& opt, const std::vector<std::string>& names, MapperReport* report);

// An earlier model continued with more verified pairs (a superset of its own), as COLMAP's
// point_triangulator and bundle_adjuster continue a model: its registrations kept, points
// triangulated from the longer tracks, images it lacks registered where they now can be, the
// final adjustment. The incremental decisions that made the model are not taken again.
SfmReconstruction ExtendModel(const std::vector<ImageFeatures>& feats, const std::vector<VerifiedPair>& pairs, const SfmReconstruction& model,
                              const std::vector<int>& camera_of_image, const MapperOptions& opt, const std::vector<std::string>& names,
                              MapperReport* report);

// COLMAP's point_triangulator: with every pose known (camera-to-world, per image) and the
// intrinsics fixed, tracks are triangulated, the points alone adjusted, filtered and
// re-triangulated. Every image counts as registered.
SfmReconstruction TriangulateWithKnownPoses(const std::vector<ImageFeatures>& feats, const std::vector<VerifiedPair>& pairs,
                                            const std::vector<SfmCamera>& cameras, const std::vector<int>& camera_of_image,
                                            const std::vector<Pose>& camera_to_world, const MapperOptions& opt, MapperReport* report);

}  // namespace dage
