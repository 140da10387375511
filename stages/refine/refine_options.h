// Options of the refine stage (Ceres bundle adjustment of poses over multi-view tracks).
#pragma once

#include "base/options_model.h"

namespace dage {

struct RefineOptions {
  bool enabled = false;
  bool refine_focal = false;
  bool per_frame_focal = false;
  bool free_scale = false;
  double huber_px = 1.0;
  int max_iterations = 100;
  int max_features = 8000;
  double ratio = 0.8;
  double overlap_min_fraction = 0.1;
  double max_reproj_px = 4.0;
  double max_init_depth_rel = 0.05;
  template <class V> void Visit(V&& v) {
    DAGE_OPTION(enabled, "", "Run the refine stage");
    DAGE_OPTION(refine_focal, "", "Also adjust the focal (shared unless per_frame_focal)");
    DAGE_OPTION(per_frame_focal, "", "One focal per frame");
    DAGE_OPTION(free_scale, "", "Let the scene scale move (off keeps the metric scale)");
    DAGE_OPTION(huber_px, "px", "Huber loss scale");
    DAGE_OPTION(max_iterations, "count", "Ceres iterations");
    DAGE_OPTION(max_features, "count", "SIFT features per frame for the tracks");
    DAGE_OPTION(ratio, "", "Lowe ratio test");
    DAGE_OPTION(overlap_min_fraction, "fraction", "Frames overlap when this share of sampled points projects into the other");
    DAGE_OPTION(max_reproj_px, "px", "Observations above this after refinement are rejected");
    DAGE_OPTION(max_init_depth_rel, "fraction", "Track initialisation: relative disagreement of pointmap depths allowed");
  }
};

}  // namespace dage
