// Fuse: per-frame pointmaps to one world-space cloud (confidence and edge filtering, optional
// masks, multi-view consistency, optional ICP, voxel grid, outlier removal, normals).
#pragma once
#include <nlohmann/json.hpp>
#include <string>

#include "scene/frame.h"
#include "scene/point_cloud.h"
#include "scene/prediction.h"
#include "stages/fuse/fuse_options.h"

namespace dage {

struct FuseReport {
  size_t input_points = 0, after_confidence = 0, after_consistency = 0, after_voxel = 0, after_outliers = 0;
  std::vector<std::string> icp_rejected;
  nlohmann::json icp_moved = nlohmann::json::array();  // frames ICP moved: name, translation, rotation
  double extent = 0;
};

// frames may be empty of images (then colours are grey).
PointCloud FusePrediction(const std::vector<Frame>& frames, Prediction& pred, const FuseOptions& opt, FuseReport* report);

}  // namespace dage
