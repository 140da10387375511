// Options of the refine stage (Ceres bundle adjustment of poses over multi-view tracks).
#pragma once

namespace dage {

struct RefineOptions {
  bool refine_focal = false;       // --refine-focal: also adjust the focal (shared unless per_frame_focal)
  bool per_frame_focal = false;
  bool free_scale = false;         // --free-scale: let the scene scale move (off keeps the metric scale)
  double huber_px = 1.0;           // Huber loss scale, pixels
  int max_iterations = 100;        // Ceres iterations
  int max_features = 8000;         // SIFT features per frame for the tracks
  double ratio = 0.8;              // Lowe ratio
  double overlap_min_fraction = 0.1;  // frames overlap when this fraction of sampled points project into the other
  double max_reproj_px = 4.0;      // observations above this after refinement are rejected
  double max_init_depth_rel = 0.05;   // track init: relative disagreement of pointmap depths allowed
};

}  // namespace dage
