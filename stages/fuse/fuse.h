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
// unit_dir (may be empty): where work units keep each frame's share of the cloud (its kept
// pixels in world coordinates, before ICP), <unit_dir>/frames/<i>.bin; a share found there is
// read back instead of computed.
// only (may be null): compute and write those frames' shares only (a work unit) and return an
// empty cloud; their images are the only ones needed.
PointCloud FusePrediction(const std::vector<Frame>& frames, Prediction& pred, const FuseOptions& opt, FuseReport* report,
                          const std::string& unit_dir = "", const std::vector<int>* only = nullptr);

}  // namespace dage
