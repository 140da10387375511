// Options of the fuse stage (pointmaps to one clean world-space cloud).
#pragma once
#include <string>

namespace dage {

struct FuseOptions {
  double conf_threshold = 0.0;       // absolute confidence threshold (used when conf_percentile < 0)
  double conf_percentile = -1.0;     // drop this percentile of confidence (0-100) per frame; <0: absolute
  double edge_rel_depth = 0.02;      // edge mask: second difference of inverse depth, relative to the pixel's
  std::string mask_dir;              // optional mask images (NAME.png, 0 = drop)
  int min_consistent_views = 1;      // keep a point if at least K other frames see it at a consistent depth
  double consistency_rel_depth = 0.02;  // relative depth tolerance of that check
  bool icp = false;                  // point-to-plane ICP of each frame against the model built so far
  double icp_max_translation_rel = 0.02;  // reject ICP moves larger than this fraction of the extent
  double icp_max_rotation_deg = 2.0;      // reject ICP rotations larger than this
  double voxel_size_rel = 0.002;     // voxel grid size as a fraction of the scene extent (0 = off)
  int outlier_neighbours = 16;       // statistical outlier removal: neighbours
  double outlier_std = 2.5;          // statistical outlier removal: std-dev multiplier (0 = off)
  int normal_neighbours = 20;        // PCL normal estimation neighbours
  int max_points_per_frame = 400000; // uniform subsampling of large pointmaps
};

}  // namespace dage
