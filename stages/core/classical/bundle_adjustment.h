// Ceres bundle adjustment of an SfmReconstruction: poses (quaternion manifold), 3D points and,
// by option, the shared focal, principal point and lens coefficients; Huber loss on pixel
// residuals of the keypoints as measured (through the lens).
#pragma once
#include <set>

#include "stages/core/classical/reconstruction.h"

namespace dage {

struct BundleOptions {
  int max_iterations = 50;
  double function_tolerance = 1e-6;   // an adjustment ends when an iteration lowers the cost by less than this share (Ceres' default)
  double huber_px = 1.0;              // Huber loss scale, pixels
  bool refine_focal = true;
  bool refine_principal_point = false;
  bool refine_lens = false;           // the lens coefficients the camera's model has
  double principal_point_prior_px = 0;  // > 0: sigma (px) of a prior holding cx, cy near their starting values
  int fixed_image = -1;               // pose held constant (gauge); -1: the first registered
  std::set<int> variable_images;      // non-empty: only these poses move (local BA)
  bool fix_poses = false;             // every pose held (known poses: only the points move)
  int num_threads = 2;
};

struct BundleReport {
  double initial_rmse_px = 0, final_rmse_px = 0;
  int residuals = 0;
};

BundleReport BundleAdjust(SfmReconstruction& r, const BundleOptions& opt);

}  // namespace dage
