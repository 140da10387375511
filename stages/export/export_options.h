// Options of the export stage.
#pragma once
#include <string>

namespace dage {

struct ExportOptions {
  std::string formats = "colmap-bin,colmap-txt,ply";  // colmap-bin,colmap-txt,dense,ply,bundler,glb
  std::string camera_model = "PINHOLE";    // SIMPLE_PINHOLE | PINHOLE | SIMPLE_RADIAL | RADIAL | OPENCV
  bool per_frame_cameras = false;          // one COLMAP camera per image
  double track_rel_depth = 0.02;           // pointmap tracks: relative depth tolerance of the occlusion test
  bool keep_single_view = false;           // keep points seen by one frame only
  int max_points = 200000;                 // pointmap tracks: at most this many 3D points
  double voxel_rel = 0.0;                  // voxel subsampling of track points (fraction of the camera spread; 0 = off)
  bool ascii_ply = false;
};

}  // namespace dage
