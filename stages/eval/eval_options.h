// Options of the eval stage.
#pragma once
#include <string>

namespace dage {

struct EvalOptions {
  std::string gt;                 // ground-truth spec (folder or file, optional ?every=N&frames=a-b)
  bool metric = false;            // SE(3) alignment instead of Sim(3)
  double icp_threshold = 0.1;     // cloud ICP correspondence threshold, scene units (DAGE/Pi3 protocol)
  double fscore_threshold = 0.0;  // F-score distance; 0 = 0.5 % of the GT extent
  double delta_threshold = 1.25;  // depth delta threshold
  double pointmap_delta = 0.25;   // pointmap delta^p threshold
  int max_eval_points = 200000;   // subsample clouds above this for the nearest-neighbour metrics
  int report_frames = 3;          // frames shown side by side in the HTML report
};

}  // namespace dage
