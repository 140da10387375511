// Ties a reconstruction to a scan's frame the way Tanks and Temples does: an initial similarity
// (from camera centres, or a given transform), then point-to-point ICP with scale at three
// scales: voxel tau with correspondences up to 80 tau, voxel tau / 2 up to 20 tau, then the
// uniformly thinned clouds up to 2 tau (the toolbox's registration_vol_ds / registration_unif).
#pragma once
#include <string>
#include <vector>

#include "fusion/alignment.h"
#include "scene/point_cloud.h"
#include "stages/eval/scan_io.h"

namespace dage {

struct IcpStageReport {
  double voxel = 0, max_correspondence = 0;
  size_t recon_points = 0, scan_points = 0;
  double inlier_share = 0, inlier_rmse = 0;  // of the reconstruction points after the stage
};

struct ScanAlignmentOptions {
  double tau = 0;                 // scene units
  int iterations = 20;            // per stage, as the toolbox
  size_t max_points = 4000000;    // the uniform stage thins above this (the toolbox's MAX_POINT_NUMBER)
  bool with_scale = true;
};

// Returns the reconstruction-to-scan similarity; `init` maps the reconstruction near the scan.
// The refinement is kept only when it does not lower the F-score at 2 tau (both directions, so a
// shrunken reconstruction does not pass) below the initial alignment's: clutter the scan does not
// hold, outside a crop, can drag ICP off a good initial alignment. *outcome says which was
// returned, with both scores.
struct ScanAlignmentOutcome {
  bool refinement_kept = true;
  double initial_fscore = 0, refined_fscore = 0;  // F-score at 2 tau, on the thinned clouds
};
Sim3 RefineAlignmentToScan(const PointCloud& recon, const PointCloud& scan, const Sim3& init, const CropVolume* crop,
                           const ScanAlignmentOptions& opt, std::vector<IcpStageReport>* stages, ScanAlignmentOutcome* outcome = nullptr);

PointCloud Transformed(const PointCloud& c, const Sim3& T);
// Composition: (a * b)(x) = a(b(x)).
Sim3 Compose(const Sim3& a, const Sim3& b);

}  // namespace dage
