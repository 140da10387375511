// The DAGE network core: runs the dual-stream network on the frames and maps its output to
// the Prediction contract (metric pointmaps, confidence logits, camera-to-world poses,
// intrinsics from focal/shift recovery).
#pragma once
#include <nlohmann/json.hpp>
#include <vector>

#include "scene/frame.h"
#include "scene/prediction.h"
#include "stages/core/dage_core_options.h"

namespace dage {

// known_intrinsics (may be null): the cameras' intrinsics at the frames' resolution (or at the
// resolution they state). The focal is then given to the focal/shift recovery (only the shift is
// solved, as the official fov_x branch does) and the prediction carries these intrinsics.
Prediction RunDageCore(const std::vector<Frame>& frames, const DageCoreOptions& opt, const Intrinsics* known_intrinsics, nlohmann::json* report);

// How many frames one pass of the network may take within budget_gib (0: half the machine's
// memory): the weights (their file size, fp32) and a working set of about 1.5 GiB plus 0.15 GiB
// per frame, as measured at full size (4 frames / HR 1200: 6.4 GiB; 8 frames / HR 3519: 7.4 GiB).
int DageFramesWithinMemory(const DageCoreOptions& opt, double budget_gib);

}  // namespace dage
