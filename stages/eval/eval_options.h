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
  template <class V> void Visit(V&& v) {
    DAGE_OPTION(gt, "path", "Ground truth: a dataset folder or file, optionally ?every=N&frames=a-b (empty: eval skipped)");
    DAGE_OPTION(metric, "", "SE(3) alignment instead of Sim(3)");
    DAGE_OPTION(icp_threshold, "scene units", "Cloud ICP correspondence threshold (DAGE/Pi3 protocol)");
    DAGE_OPTION(fscore_threshold, "scene units", "F-score distance (0: 0.5 % of the ground-truth extent)");
    DAGE_OPTION(delta_threshold, "ratio", "Depth delta threshold");
    DAGE_OPTION(pointmap_delta, "fraction", "Pointmap delta^p threshold");
    DAGE_OPTION(max_eval_points, "count", "Clouds above this are subsampled for the nearest-neighbour metrics");
    DAGE_OPTION(report_frames, "count", "Frames shown side by side in the HTML report");
  }
};

}  // namespace dage
