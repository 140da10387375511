// Dataset loaders: each reads images plus whatever ground truth its format has.
#pragma once
#include <string>

#include "datasets/ground_truth.h"

namespace dage {

struct SelectOptions {
  int every = 1;        // keep every N-th frame
  int first = 0;        // first frame index kept (--frames a-b)
  int last = -1;        // last frame index kept, -1 = to the end
  bool with_depth = true;
};

// Middlebury multi-view: <name>_par.txt with "name k11..k33 r11..r33 t1 t2 t3" per image.
GroundTruth LoadMiddlebury(const std::string& par_file_or_dir, const SelectOptions& sel = {});
// 7-Scenes style RGB-D folder: frame-N.color.(jpg|png), frame-N.depth.png (mm), frame-N.pose.txt.
GroundTruth Load7Scenes(const std::string& dir, const SelectOptions& sel = {});
// TUM RGB-D: rgb.txt, depth.txt, groundtruth.txt (timestamp association, depth / 5000).
GroundTruth LoadTum(const std::string& dir, const SelectOptions& sel = {});
// DTU in the MVSNet layout (Cameras/NNNNNNNN_cam.txt, images in Rectified/ or images/).
GroundTruth LoadDtuMvsnet(const std::string& dir, const SelectOptions& sel = {});
// NeuS/IDR layout: cameras_sphere.npz (world_mat_i, scale_mat_i), image/ or images/.
GroundTruth LoadDtuNeus(const std::string& dir, const SelectOptions& sel = {});
// NeRF / instant-ngp transforms.json (OpenGL camera axes converted to OpenCV).
GroundTruth LoadTransformsJson(const std::string& path, const SelectOptions& sel = {});
// Plain text: one line per frame "name fx fy cx cy m00 m01 ... m33" (camera-to-world, row-major).
GroundTruth LoadPlainPoses(const std::string& path, const SelectOptions& sel = {});
// A COLMAP sparse model folder (cameras/images .txt or .bin) as reference poses.
GroundTruth LoadColmapModel(const std::string& dir, const SelectOptions& sel = {});
// Robovision benchmark capture: image_cameraNN.png with HALCON intrinsics_cameraNN.txt and
// extrinsics_cameraNN.txt, reference.ply as the surface.
GroundTruth LoadRobovision(const std::string& dir, const SelectOptions& sel = {});
bool IsRobovisionCapture(const std::string& dir);

// Detects the format of SPEC (a folder or file) and loads it. SPEC may end with
// "?every=N&frames=a-b" for selection. Throws dage::Error naming SPEC when no format fits.
GroundTruth LoadGroundTruth(const std::string& spec, SelectOptions sel = {});

// Applies --every / --frames to a loaded set.
GroundTruth Select(const GroundTruth& gt, const SelectOptions& sel);

}  // namespace dage
