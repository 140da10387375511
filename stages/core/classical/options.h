// Every tunable number of the classical core, with its unit.
#pragma once
#include <optional>
#include <string>

#include "scene/camera.h"

namespace dage {

struct FeatureOptions {
  int max_features = 8000;            // SIFT keypoints kept per image (strongest first)
  double contrast_threshold = 0.02;   // OpenCV SIFT contrast threshold (lower finds more on weak texture)
  double edge_threshold = 10.0;       // OpenCV SIFT edge threshold
  int max_image_size = 3200;          // pixels; larger images are downscaled for extraction
};

struct MatchingOptions {
  std::string mode = "auto";          // auto | exhaustive | sequential
  int exhaustive_max_frames = 40;     // auto: exhaustive up to this many frames, else sequential
  int sequential_window = 8;          // frames matched before and after each frame
  int loop_candidates = 5;            // extra most-similar frames (bag of words) per frame, sequential mode
  double ratio = 0.8;                 // Lowe ratio test
  int min_matches = 20;               // putative matches needed to attempt verification
  int min_inliers = 20;               // verified inliers needed to keep a pair
  double max_error_px = 2.0;          // RANSAC epipolar threshold, pixels
  double confidence = 0.9999;         // RANSAC confidence
};

struct MapperOptions {
  double init_min_angle_deg = 4.0;     // median triangulation angle required for the initial pair
  double init_max_homography_ratio = 0.85;  // initial pair: reject when a homography explains this share of inliers
  double min_tri_angle_deg = 1.5;      // minimum triangulation angle of a new point
  double max_reproj_px = 4.0;          // observations above this after BA are removed
  int min_pnp_inliers = 20;            // 2D-3D inliers to register an image
  double pnp_error_px = 6.0;           // PnP RANSAC threshold, pixels
  int ba_max_iterations = 50;          // Ceres iterations per global bundle adjustment
  double huber_px = 1.0;               // Huber loss scale, pixels
  bool refine_focal = true;            // refine the shared focal (off when intrinsics are given)
  bool refine_principal_point = true;  // refine cx, cy in the last bundle adjustment (focal not given)
  int principal_point_min_images = 8;  // ...only with at least this many registered images
  double principal_point_max_shift = 0.1;  // ...and reverted when it moves more than this fraction of the image
  int min_track_length = 2;            // observations per kept 3D point
};

struct PatchMatchOptions {
  double scale = 1.0;                 // depth-map resolution as a fraction of the input (1: 640x480 kept)
  int max_side = 800;                 // pixels; the depth map's long side is capped at this
  int num_sources = 5;                // source views per reference frame
  int window_radius = 5;              // NCC window half size, pixels
  int window_step = 2;                // NCC window sampling step, pixels
  int iterations = 4;                 // red-black propagation iterations, photometric pass
  int geom_iterations = 2;            // iterations of the geometric pass (0: photometric only), which
                                      // re-optimises every map against its sources' photometric maps
  double geom_weight = 0.3;           // geometric pass: cost per pixel of forward-backward reprojection error
  double geom_max_cost_px = 3.0;      // geometric pass: the reprojection error is capped at this, pixels
  double sigma_color = 0.2;           // bilateral weight: intensity sigma (intensities in [0,1])
  double sigma_spatial = 3.0;         // bilateral weight: spatial sigma, pixels
  double ncc_cost_max = 0.6;          // pixels whose best cost (1 - NCC) exceeds this are invalid
  int top_k_sources = 2;              // cost = mean of the k best source costs (robust to occlusion)
  double min_tri_angle_deg = 1.0;     // sources below this angle with the reference are not used
  double geom_max_reproj_px = 1.5;    // geometric consistency: forward-backward reprojection error
  double geom_max_rel_depth = 0.01;   // geometric consistency: relative depth difference
  int geom_min_consistent = 1;        // other views that must agree for a pixel to stay
  int speckle_max_area_px = 100;      // connected regions smaller than this are dropped (pixels at
                                      // 640x480, scaled with the depth-map area); 0: off
  double speckle_rel_depth = 0.05;    // neighbours belong to one region when depths differ less than this
  uint32_t seed = 1;                  // random initialisation seed (results are deterministic)
};

struct ClassicalOptions {
  FeatureOptions features;
  MatchingOptions matching;
  MapperOptions mapper;
  PatchMatchOptions mvs;
  bool per_frame_camera = false;                // --camera per-frame
  std::optional<Intrinsics> known_intrinsics;   // --intrinsics: fixed, not refined
  double default_focal_factor = 1.2;            // initial focal = factor * max(W, H) without EXIF
  bool self_calibrate = false;                  // initial focal from fundamental matrices (degenerate when optical axes meet)
  bool dense = true;                            // run PatchMatch (off: sparse only)
};

}  // namespace dage
