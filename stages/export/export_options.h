// Options of the export stage.
#pragma once
#include <string>

#include "base/options_model.h"

namespace dage {

struct ExportOptions {
  std::string formats = "colmap-bin,colmap-txt,ply";
  std::string camera_model = "auto";
  bool per_frame_cameras = false;
  double track_rel_depth = 0.02;
  bool keep_single_view = false;
  int max_points = 200000;
  double voxel_rel = 0.0;
  bool ascii_ply = false;
  template <class V> void Visit(V&& v) {
    DAGE_OPTION(formats, "list", "Comma-separated: colmap-bin, colmap-txt, dense, ply, bundler, glb");
    DAGE_OPTION(camera_model, "auto|SIMPLE_PINHOLE|PINHOLE|SIMPLE_RADIAL|RADIAL|OPENCV", "COLMAP camera model of the sparse model (auto: the one that holds the lens the core estimated; PINHOLE without one)");
    DAGE_OPTION(per_frame_cameras, "", "One COLMAP camera per image even when frames share one");
    DAGE_OPTION(track_rel_depth, "fraction", "Pointmap tracks: relative depth tolerance of the occlusion test");
    DAGE_OPTION(keep_single_view, "", "Keep points seen by one frame only");
    DAGE_OPTION(max_points, "count", "Pointmap tracks: at most this many 3D points");
    DAGE_OPTION(voxel_rel, "fraction", "Voxel subsampling of track points, as a fraction of the camera spread (0: off)");
    DAGE_OPTION(ascii_ply, "", "Write PLY files as ASCII instead of binary");
  }
};

}  // namespace dage
