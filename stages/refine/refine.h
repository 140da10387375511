// Refine: Ceres bundle adjustment of all poses (and optionally focal) over SIFT tracks between
// overlapping frames, 3D points initialised from the predicted pointmaps.
#pragma once
#include <string>

#include "scene/frame.h"
#include "scene/prediction.h"
#include "stages/refine/refine_options.h"

namespace dage {

struct RefineReport {
  double rmse_before_px = 0, rmse_after_px = 0;
  int tracks = 0, observations = 0, pairs = 0;
  std::vector<double> per_frame_error_px;
  std::vector<std::string> rejected;  // "name: why"
};

// Refines pred's poses in place (local pointmaps unchanged). Throws dage::Error on bad input.
RefineReport RefinePrediction(const std::vector<Frame>& frames, Prediction& pred, const RefineOptions& opt);

}  // namespace dage
