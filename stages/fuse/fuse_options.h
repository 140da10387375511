// Options of the fuse stage (pointmaps to one clean world-space cloud).
#pragma once
#include <string>

#include "base/options_model.h"

namespace dage {

struct FuseOptions {
  double conf_threshold = 0.0;
  double conf_percentile = -1.0;
  double edge_rel_depth = 0.02;
  std::string mask_dir;
  int min_consistent_views = 1;
  double consistency_rel_depth = 0.02;
  bool icp = false;
  double icp_max_translation_rel = 0.02;
  double icp_max_rotation_deg = 2.0;
  double icp_voxel_rel = 0.004;
  double icp_max_distance_rel = 0.02;
  int icp_iterations = 30;
  int icp_min_model_points = 1000;
  double voxel_size_rel = 0.002;
  int outlier_neighbours = 16;
  double outlier_std = 2.5;
  int normal_neighbours = 20;
  int max_points_per_frame = 400000;
  int consistency_neighbours = 10;
  int frames_per_unit = 8;
  template <class V> void Visit(V&& v) {
    DAGE_OPTION(conf_threshold, "", "Absolute confidence threshold (used when conf_percentile < 0)");
    DAGE_OPTION(conf_percentile, "percent", "Drop this percentile of confidence per frame (0-100; < 0: absolute threshold)");
    DAGE_OPTION(edge_rel_depth, "fraction", "Edge mask: second difference of inverse depth, relative to the pixel's");
    DAGE_OPTION(mask_dir, "path", "Folder of mask images NAME.png (0 = drop)");
    DAGE_OPTION(min_consistent_views, "count", "Keep a point if at least this many other frames see it at a consistent depth");
    DAGE_OPTION(consistency_rel_depth, "fraction", "Relative depth tolerance of that check");
    DAGE_OPTION(consistency_neighbours, "count", "Frames (closest, similar view direction) asked by that check");
    DAGE_OPTION(icp, "", "Point-to-plane ICP of each frame against the model built so far; corrected poses go to later stages");
    DAGE_OPTION(icp_max_translation_rel, "fraction", "Reject ICP moves larger than this fraction of the extent");
    DAGE_OPTION(icp_max_rotation_deg, "deg", "Reject ICP rotations larger than this");
    DAGE_OPTION(icp_voxel_rel, "fraction", "ICP works on clouds thinned to voxels of this fraction of the extent");
    DAGE_OPTION(icp_max_distance_rel, "fraction", "ICP correspondence distance, fraction of the extent");
    DAGE_OPTION(icp_iterations, "count", "ICP iterations per frame");
    DAGE_OPTION(icp_min_model_points, "count", "A frame is aligned only once the model has this many points");
    DAGE_OPTION(voxel_size_rel, "fraction", "Voxel grid size as a fraction of the scene extent (0: off)");
    DAGE_OPTION(outlier_neighbours, "count", "Statistical outlier removal: neighbours");
    DAGE_OPTION(outlier_std, "std devs", "Statistical outlier removal: multiplier (0: off)");
    DAGE_OPTION(normal_neighbours, "count", "PCL normal estimation neighbours");
    DAGE_OPTION(max_points_per_frame, "count", "Uniform subsampling of larger pointmaps");
    DAGE_OPTION(frames_per_unit, "frames", "Frames per work unit of the per-frame part of fusion (--executor slurm: one task each)");
  }
};

}  // namespace dage
