// Every tunable number of the classical core, with its unit and help, declared once (Visit).
#pragma once
#include <cstdint>
#include <string>

#include "base/options_model.h"

namespace dage {

struct FeatureOptions {
  int max_features = 8000;
  double contrast_threshold = 0.02;
  double edge_threshold = 10.0;
  int max_image_size = 3200;
  double min_features_per_megapixel = 1500;
  double min_contrast_threshold = 0.0025;
  bool estimate_affine_shape = false;
  bool domain_size_pooling = false;
  double dsp_min_scale = 1.0 / 6;
  double dsp_max_scale = 3.0;
  int dsp_num_scales = 10;
  bool covariant_retry = true;
  double covariant_retry_below_degree = 3.0;
  int covariant_retry_max_features = 16000;
  template <class V> void Visit(V&& v) {
    DAGE_OPTION(max_features, "count", "SIFT keypoints kept per image (strongest first)");
    DAGE_OPTION(contrast_threshold, "", "OpenCV SIFT contrast threshold (lower finds more on weak texture)");
    DAGE_OPTION(min_features_per_megapixel, "1/MP", "Adaptive detection: an image with fewer keypoints (at most max_features / 2) is detected again at half the contrast threshold (0: off)");
    DAGE_OPTION(min_contrast_threshold, "", "Adaptive detection: the contrast threshold is not lowered below this");
    DAGE_OPTION(edge_threshold, "", "OpenCV SIFT edge threshold");
    DAGE_OPTION(max_image_size, "px", "Images with a longer side are downscaled for extraction");
    DAGE_OPTION(estimate_affine_shape, "",
                "Affine-adapted keypoints (VLFeat's covariant detector, as COLMAP's SiftExtraction.estimate_affine_shape): views 40-60 deg apart match; several times slower");
    DAGE_OPTION(domain_size_pooling, "", "DSP-SIFT descriptors (VLFeat's covariant detector): mean of descriptors over dsp_num_scales patch sizes");
    DAGE_OPTION(dsp_min_scale, "", "Domain-size pooling: the smallest patch size, relative to the keypoint's own");
    DAGE_OPTION(dsp_max_scale, "", "Domain-size pooling: the largest patch size, relative to the keypoint's own");
    DAGE_OPTION(dsp_num_scales, "count", "Domain-size pooling: patch sizes pooled");
    DAGE_OPTION(covariant_retry, "",
                "A small exhaustive set whose verified pairs link each view with fewer than covariant_retry_below_degree others is matched again with affine-covariant DSP-SIFT; the matching with more verified pairs is kept");
    DAGE_OPTION(covariant_retry_below_degree, "pairs per view", "Covariant retry: mean number of verified pairs per view below which it runs");
    DAGE_OPTION(covariant_retry_max_features, "count",
                "Covariant retry with known focal lengths: keypoints kept per image (the adaptive detection aims at half of it; with a self-calibrated focal the retry keeps max_features); the retry's sets are small and thinly linked, where every correspondence counts");
  }
};

struct MatchingOptions {
  std::string mode = "auto";
  int exhaustive_max_frames = 40;
  int sequential_window = 8;
  int loop_candidates = 5;
  int retrieval_neighbours = 20;
  int vocabulary_branching = 10;
  int vocabulary_depth = 4;
  int vocabulary_sample = 200000;
  double ratio = 0.8;
  int min_matches = 20;
  int min_inliers = 20;
  double max_error_px = 2.0;
  double confidence = 0.9999;
  int guided_max_inliers = 150;
  bool model_guided = true;
  double model_guided_min_covisible = 0.2;
  double model_guided_max_angle_deg = 60;
  template <class V> void Visit(V&& v) {
    DAGE_OPTION(mode, "auto|exhaustive|sequential|retrieval|ring",
                "Which image pairs are matched (auto: exhaustive for small sets, else sequential for a video and retrieval for images; ring: a closed ring or turntable in name order, sequential_window neighbours on both sides)");
    DAGE_OPTION(exhaustive_max_frames, "count", "auto: exhaustive up to this many frames");
    DAGE_OPTION(retrieval_neighbours, "count", "Retrieval: the most similar images each image is matched with (vocabulary tree)");
    DAGE_OPTION(vocabulary_branching, "count", "Vocabulary tree: clusters per node");
    DAGE_OPTION(vocabulary_depth, "count", "Vocabulary tree: levels (up to branching^depth words)");
    DAGE_OPTION(vocabulary_sample, "count", "Vocabulary tree: descriptors sampled evenly from all images to train it");
    DAGE_OPTION(sequential_window, "frames", "Frames matched before and after each frame (sequential, ring)");
    DAGE_OPTION(loop_candidates, "count", "Extra most-similar frames (vocabulary tree) per frame outside the window (sequential)");
    DAGE_OPTION(ratio, "", "Lowe ratio test");
    DAGE_OPTION(min_matches, "count", "Putative matches needed to attempt verification");
    DAGE_OPTION(min_inliers, "count", "Verified inliers needed to keep a pair");
    DAGE_OPTION(max_error_px, "px", "RANSAC epipolar threshold");
    DAGE_OPTION(confidence, "probability", "RANSAC confidence");
    DAGE_OPTION(guided_max_inliers, "count", "Exhaustive matching with known focal lengths: pairs with fewer inliers are matched again along their epipolar lines (0: off)");
    DAGE_OPTION(model_guided, "", "Exhaustive matching with known focal lengths: after a first model, unmatched co-visible pairs are matched along its epipolar lines and the model is rebuilt");
    DAGE_OPTION(model_guided_min_covisible, "fraction", "Model-guided matching: share of either image's model points the other must see");
    DAGE_OPTION(model_guided_max_angle_deg, "deg", "Model-guided matching: largest angle between the two viewing rays of a co-visible point");
  }
};

struct MapperOptions {
  double init_min_angle_deg = 4.0;
  double init_max_homography_ratio = 0.85;
  int init_candidates = 60;
  int init_wide_candidates = 200;
  int init_attempts = 3;
  double init_retry_below_share = 0.8;
  double min_tri_angle_deg = 1.5;
  double max_reproj_px = 4.0;
  int min_pnp_inliers = 20;
  double pnp_error_px = 6.0;
  int ba_max_iterations = 50;
  double ba_function_tolerance = 1e-6;
  double huber_px = 1.0;
  bool refine_focal = true;
  bool refine_principal_point = true;
  bool refine_lens = true;
  int lens_min_images = 5;
  double lens_min_rmse_gain = 0.01;
  int principal_point_min_images = 8;
  double principal_point_max_shift = 0.1;
  double principal_point_prior = 0.02;
  int min_track_length = 2;
  double check_min_registered_share = 0.5;
  double check_min_front_share = 0.95;
  double check_max_rmse_px = 2.0;
  template <class V> void Visit(V&& v) {
    DAGE_OPTION(init_min_angle_deg, "deg", "Median triangulation angle required for the initial pair");
    DAGE_OPTION(init_attempts, "count", "Models grown from different initial pairs while the largest so far stays small");
    DAGE_OPTION(init_retry_below_share, "fraction", "A model registering a smaller share of the frames is grown again from an initial pair outside it");
    DAGE_OPTION(init_max_homography_ratio, "fraction", "Initial pair: rejected when a homography explains this share of inliers");
    DAGE_OPTION(init_candidates, "count", "Initial pair: best-connected pairs tried first");
    DAGE_OPTION(init_wide_candidates, "count", "Initial pair: when those all lack parallax, pairs tried next in order of the matches no homography explains (a dense capture's wide pairs)");
    DAGE_OPTION(min_tri_angle_deg, "deg", "Minimum triangulation angle of a new point");
    DAGE_OPTION(max_reproj_px, "px", "Observations above this after bundle adjustment are removed");
    DAGE_OPTION(min_pnp_inliers, "count", "2D-3D inliers needed to register an image");
    DAGE_OPTION(pnp_error_px, "px", "PnP RANSAC threshold");
    DAGE_OPTION(ba_max_iterations, "count", "Ceres iterations per global bundle adjustment");
    DAGE_OPTION(ba_function_tolerance, "fraction", "A bundle adjustment ends when an iteration lowers the cost by less than this share (with a Huber loss the last steps keep succeeding at a tiny gain)");
    DAGE_OPTION(huber_px, "px", "Huber loss scale");
    DAGE_OPTION(refine_focal, "", "Refine the shared focal (off when intrinsics are given)");
    DAGE_OPTION(refine_lens, "", "Refine the lens coefficients of the camera model (off when intrinsics are given)");
    DAGE_OPTION(lens_min_images, "count", "Lens coefficients held at their start until this many images are registered");
    DAGE_OPTION(lens_min_rmse_gain, "fraction", "The estimated lens is kept only when it lowers the final reprojection RMSE by this share against the same model without it");
    DAGE_OPTION(refine_principal_point, "", "Refine cx, cy in the last bundle adjustment (focal not given)");
    DAGE_OPTION(principal_point_min_images, "count", "Principal point refined only with at least this many registered images");
    DAGE_OPTION(principal_point_max_shift, "fraction", "Principal point reverted when it moves more than this fraction of the image");
    DAGE_OPTION(principal_point_prior, "fraction", "Sigma of a prior holding the principal point at the image centre, as a fraction of the long side (0: none)");
    DAGE_OPTION(min_track_length, "count", "Observations per kept 3D point");
    DAGE_OPTION(check_min_registered_share, "fraction", "Model check: a model with a smaller share of the frames registered is an error");
    DAGE_OPTION(check_min_front_share, "fraction", "Model check: each registered frame must see at least this share of its points in front of it");
    DAGE_OPTION(check_max_rmse_px, "px", "Model check: largest accepted reprojection RMSE of the final model");
  }
};

struct PatchMatchOptions {
  double scale = 1.0;
  int max_side = 800;
  int num_sources = 5;
  int window_radius = 5;
  int window_step = 2;
  int iterations = 4;
  int coarse_levels = 2;
  int min_coarse_side_px = 160;
  int fine_iterations = 1;
  int finest_iterations = 1;
  int fine_neighbours = 8;
  int geom_iterations = 1;
  double geom_weight = 0.3;
  double geom_max_cost_px = 3.0;
  double sigma_color = 0.2;
  double sigma_spatial = 3.0;
  double ncc_cost_max = 0.6;
  int top_k_sources = 2;
  double min_tri_angle_deg = 1.0;
  double geom_max_reproj_px = 1.5;
  double geom_max_rel_depth = 0.01;
  int geom_min_consistent = 1;
  int speckle_max_area_px = 100;
  double speckle_rel_depth = 0.05;
  uint32_t seed = 1;
  std::string depth_prior;
  double prior_range_factor = 1.5;
  template <class V> void Visit(V&& v) {
    DAGE_OPTION(scale, "fraction", "Depth-map resolution as a fraction of the input");
    DAGE_OPTION(max_side, "px", "The depth map's long side is capped at this");
    DAGE_OPTION(num_sources, "count", "Source views per reference frame");
    DAGE_OPTION(window_radius, "px", "NCC window half size");
    DAGE_OPTION(window_step, "px", "NCC window sampling step");
    DAGE_OPTION(iterations, "count", "Red-black propagation iterations of the photometric pass at the coarsest level");
    DAGE_OPTION(coarse_levels, "count", "Half-resolution levels solved first, each initialising the next finer one (0: single scale)");
    DAGE_OPTION(min_coarse_side_px, "px", "Fewer coarse levels when the coarsest one's long side would fall below this");
    DAGE_OPTION(fine_iterations, "count", "Photometric iterations at the levels between the coarsest and full resolution");
    DAGE_OPTION(finest_iterations, "count", "Photometric iterations at full resolution, from the upsampled planes (the geometric pass follows them)");
    DAGE_OPTION(fine_neighbours, "count", "Propagation candidates above the coarsest level and in the geometric pass (1-8): the 4 nearest pixels first, then 4 at 5 px");
    DAGE_OPTION(geom_iterations, "count", "Iterations of the geometric pass, which re-optimises every map against its sources' photometric maps (0: off)");
    DAGE_OPTION(geom_weight, "1/px", "Geometric pass: cost per pixel of forward-backward reprojection error");
    DAGE_OPTION(geom_max_cost_px, "px", "Geometric pass: the reprojection error is capped at this");
    DAGE_OPTION(sigma_color, "intensity", "Bilateral weight: intensity sigma (intensities in [0,1])");
    DAGE_OPTION(sigma_spatial, "px", "Bilateral weight: spatial sigma");
    DAGE_OPTION(ncc_cost_max, "", "Pixels whose best cost (1 - NCC) exceeds this are invalid");
    DAGE_OPTION(top_k_sources, "count", "Cost = mean of the k best source costs (robust to occlusion)");
    DAGE_OPTION(min_tri_angle_deg, "deg", "Sources below this angle with the reference are not used");
    DAGE_OPTION(geom_max_reproj_px, "px", "Consistency vote: forward-backward reprojection error");
    DAGE_OPTION(geom_max_rel_depth, "fraction", "Consistency vote: relative depth difference");
    DAGE_OPTION(geom_min_consistent, "count", "Other views that must agree for a pixel to stay");
    DAGE_OPTION(speckle_max_area_px, "px", "Connected regions smaller than this are dropped (at 640x480, scaled with the map area; 0: off)");
    DAGE_OPTION(depth_prior, "path", "Folder of per-frame depth or pointmap priors <frame stem>.npy in any scale (aligned to the sparse points): PatchMatch starts from them");
    DAGE_OPTION(prior_range_factor, "", "With a depth prior: the depth range is the prior's 1st-99th percentile widened by this factor each way");
    DAGE_OPTION(speckle_rel_depth, "fraction", "Neighbours belong to one speckle region when depths differ less than this");
    DAGE_OPTION(seed, "", "Random initialisation seed (results are deterministic)");
  }
};

struct ClassicalOptions {
  FeatureOptions features;
  MatchingOptions matching;
  MapperOptions mapper;
  PatchMatchOptions mvs;
  double default_focal_factor = 1.2;
  std::string camera_model = "SIMPLE_RADIAL";
  bool refine_intrinsics = false;
  bool self_calibrate = false;
  bool dense = true;
  // The sections above are visited on their own (Features, Matching, Mapper, PatchMatch).
  template <class V> void Visit(V&& v) {
    DAGE_OPTION(default_focal_factor, "", "Initial focal = factor * max(W, H) without EXIF");
    DAGE_OPTION(camera_model, "SIMPLE_PINHOLE|PINHOLE|SIMPLE_RADIAL|RADIAL|OPENCV",
                "Lens model of cameras without given intrinsics, as COLMAP's (one focal: fx = fy); its coefficients are estimated by bundle adjustment");
    DAGE_OPTION(refine_intrinsics, "", "Given intrinsics (--intrinsics) are refined by bundle adjustment (focal, principal point, lens) instead of held");
    DAGE_OPTION(self_calibrate, "", "Initial focal from fundamental matrices (degenerate when optical axes meet)");
    DAGE_OPTION(dense, "", "Run PatchMatch stereo (false: sparse only)");
  }
};

}  // namespace dage
