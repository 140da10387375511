// Options of the eval stage.
#pragma once
#include <string>

#include "base/options_model.h"

namespace dage {

struct EvalOptions {
  std::string gt;
  bool metric = false;
  double icp_threshold = 0.1;
  double fscore_threshold = 0.0;
  double delta_threshold = 1.25;
  double pointmap_delta = 0.25;
  int max_eval_points = 200000;
  int report_frames = 3;
  // Against a scan (a laser or structured-light scan, a benchmark's reference cloud).
  std::string gt_scan, gt_transform, crop, dtu_obs_mask, dtu_plane;
  std::string protocols = "tnt,eth3d";
  std::string tolerances, tnt_tau, units;
  double dtu_spacing = 0.2, dtu_max_distance = 20;
  int scan_mesh_samples = 1000000;
  bool scan_icp = true;
  int viewer_points = 120000;
  template <class V> void Visit(V&& v) {
    DAGE_OPTION(gt, "path", "Ground truth: a dataset folder or file, optionally ?every=N&frames=a-b (empty: eval skipped)");
    DAGE_OPTION(metric, "", "SE(3) alignment instead of Sim(3)");
    DAGE_OPTION(icp_threshold, "scene units", "Cloud ICP correspondence threshold (DAGE/Pi3 protocol)");
    DAGE_OPTION(fscore_threshold, "scene units", "F-score distance (0: 0.5 % of the ground-truth extent)");
    DAGE_OPTION(delta_threshold, "ratio", "Depth delta threshold");
    DAGE_OPTION(pointmap_delta, "fraction", "Pointmap delta^p threshold");
    DAGE_OPTION(max_eval_points, "count", "Clouds above this are subsampled for the nearest-neighbour metrics");
    DAGE_OPTION(report_frames, "count", "Frames shown side by side in the HTML report");
    DAGE_OPTION(gt_scan, "path", "Reference scan (PLY or STL, points or mesh; a mesh is sampled by area) to score the fused cloud against");
    DAGE_OPTION(gt_transform, "path", "4x4 text matrix taking the reconstruction into the scan's frame (else: --gt cameras, else none)");
    DAGE_OPTION(crop, "path", "Tanks and Temples crop volume (crop.json) applied to both clouds");
    DAGE_OPTION(protocols, "list", "Scan protocols: tnt, dtu, eth3d (comma-separated; dtu is added when --dtu-obs-mask is given)");
    DAGE_OPTION(tolerances, "scene units", "ETH3D tolerances, comma-separated (empty: 0.1,0.2,0.5,1,2,5 % of the scan's diagonal)");
    DAGE_OPTION(tnt_tau, "scene units", "Tanks and Temples tau, comma-separated (empty: fscore_threshold, else 0.5 % of the scan's diagonal); the first also sets the ICP scales");
    DAGE_OPTION(units, "", "Name of the scene unit shown in the report (m, mm; empty: scene units)");
    DAGE_OPTION(dtu_obs_mask, "path", "DTU observation mask (ObsMask<scan>_10.mat)");
    DAGE_OPTION(dtu_plane, "path", "DTU ground plane (Plane<scan>.mat)");
    DAGE_OPTION(dtu_spacing, "scene units", "DTU thinning distance (0.2 mm in the benchmark)");
    DAGE_OPTION(dtu_max_distance, "scene units", "DTU distance cut-off (20 mm in the benchmark)");
    DAGE_OPTION(scan_mesh_samples, "count", "Points sampled from a mesh scan or mesh reconstruction");
    DAGE_OPTION(scan_icp, "", "Refine the alignment to the scan by multi-scale ICP with scale (Tanks and Temples)");
    DAGE_OPTION(viewer_points, "count", "Points in the report's 3D view");
  }
};

}  // namespace dage
