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

Prediction RunDageCore(const std::vector<Frame>& frames, const DageCoreOptions& opt, nlohmann::json* report);

}  // namespace dage
