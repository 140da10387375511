#include "stages/core/classical/classical_core.h"

#include <omp.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <array>
#include <limits>
#include <map>

#include "base/progress.h"
#include "base/error.h"
#include "export/frames_io.h"
#include "stages/core/classical/features.h"
#include "stages/core/classical/incremental_mapper.h"
#include "stages/core/classical/matching.h"
#include "stages/core/classical/model_checks.h"
#include "stages/core/classical/model_guided_matching.h"
#include "stages/core/classical/depth_prior.h"
#include "stages/core/classical/patch_match.h"
#include "scene/undistortion.h"

namespace dage {
namespace {

// The lens model a camera without known intrinsics starts with (--camera-model).
DistortionModel LensModelOption(const std::string& name) {
  try {
    return DistortionModelFromColmapName(name);
  } catch (const std::invalid_argument&) {
    Fail("--camera-model", "unknown camera model '" + name + "'", "use SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL or OPENCV");
  }
}

// PatchMatch on the pinhole images when a lens bends them by more than a tenth of a pixel (as
// COLMAP's dense pipeline runs on undistorted images), the maps then moved back onto the frames'
// own pixel grid, so the output contract (maps aligned with the input images) holds either way.
int RunPatchMatchThroughLens(const std::vector<Frame>& frames, const PatchMatchOptions& opt, Prediction& pred, std::vector<cv::Mat> priors,
                             const std::string& unit_dir, const PatchMatchUnit* only) {
  const int n = int(frames.size());
  std::vector<Intrinsics> lens(n);
  double largest = 0;
  for (int i = 0; i < n; ++i) {
    lens[i] = pred.frames[i].intrinsics;
    if (pred.frames[i].registered) largest = std::max(largest, MaxLensDisplacementPx(lens[i]));
  }
  if (largest <= 0.1) return RunPatchMatch(frames, opt, pred, priors, unit_dir, only);
  std::vector<Frame> pinhole(frames.begin(), frames.end());
  for (int i = 0; i < n; ++i) {
    if (!pred.frames[i].registered) continue;
    // (A per-frame unit loads only the images it needs.)
    if (!frames[i].image.empty()) pinhole[i].image = UndistortImage(frames[i].image, lens[i], cv::INTER_LINEAR);
    if (i < int(priors.size()) && !priors[i].empty()) priors[i] = UndistortImage(priors[i], lens[i], cv::INTER_NEAREST);
    pred.frames[i].intrinsics = lens[i].Pinhole();
  }
  spdlog::info("mvs: stereo on undistorted images (the lens moves pixels by up to {:.1f} px)", largest);
  const int reused = RunPatchMatch(pinhole, opt, pred, priors, unit_dir, only);
  if (only) return reused;
  for (int i = 0; i < n; ++i)
    if (pred.frames[i].registered) MapsThroughLens(pred.frames[i], lens[i]);
  return reused;
}

}  // namespace

ClassicalMatchingPlan PlanClassicalMatching(const std::vector<Frame>& frames, const ClassicalOptions& opt, const KnownIntrinsics* known_intrinsics,
                                            const std::vector<ImageFeatures>& feats, const std::vector<std::pair<int, int>>* given_pairs) {
  const int n = int(frames.size());
  // Cameras: one per ingest camera id (image size and EXIF camera by default); focal from the given intrinsics, EXIF, or a
  // default that is then self-calibrated from the fundamental matrices.
  std::vector<SfmCamera> cams;
  std::vector<int> cam_of(n, 0);
  bool focal_known = false;
  const DistortionModel lens_model = LensModelOption(opt.camera_model);
  auto make_cam = [&](const Frame& f) {
    SfmCamera c;
    c.model = lens_model;
    c.cx = (f.width - 1) / 2.0;
    c.cy = (f.height - 1) / 2.0;
    c.f = opt.default_focal_factor * std::max(f.width, f.height);
    return c;
  };
  const bool per_frame_camera = FramesHaveSeveralCameras(frames);
  if (known_intrinsics && known_intrinsics->shared && per_frame_camera)
    Fail("--intrinsics", "gives one fixed camera, but the frames have several (other image sizes or EXIF cameras, or --camera per-image)",
         "give a rig file with one line per image, or --camera single");
  if (known_intrinsics) {
    // One camera per distinct intrinsics (a rig file naming the same values twice shares one).
    std::map<std::array<double, 7>, int> index_of;
    for (int i = 0; i < n; ++i) {
      const auto in = known_intrinsics->For(frames[i].name, frames[i].width, frames[i].height);
      if (!in) Fail(frames[i].name, "has no intrinsics in the given rig", "add a line for it to the --intrinsics file");
      const SfmCamera c = SfmCamera::FromIntrinsics(*in);
      const std::array<double, 7> key{c.f, c.cx, c.cy, c.lens[0], c.lens[1], c.lens[2], c.lens[3]};
      const auto it = index_of.find(key);
      if (it != index_of.end()) {
        cam_of[i] = it->second;
        continue;
      }
      cam_of[i] = index_of[key] = int(cams.size());
      cams.push_back(c);
    }
    focal_known = true;
  } else if (per_frame_camera) {
    focal_known = true;
    std::map<int, int> index_of_id;
    for (int i = 0; i < n; ++i) {
      const auto it = index_of_id.find(frames[i].camera_id);
      if (it != index_of_id.end()) {
        cam_of[i] = it->second;
        continue;
      }
      SfmCamera c = make_cam(frames[i]);
      if (frames[i].ExifFocalPixels() > 0) c.f = frames[i].ExifFocalPixels();
      else focal_known = false;
      cam_of[i] = index_of_id[frames[i].camera_id] = int(cams.size());
      cams.push_back(c);
    }
  } else {
    SfmCamera c = make_cam(frames[0]);
    if (frames[0].ExifFocalPixels() > 0) {
      c.f = frames[0].ExifFocalPixels();
      focal_known = true;
    }
    cams.push_back(c);
  }
  std::vector<Eigen::Matrix3d> K(n);
  for (int i = 0; i < n; ++i) K[i] = cams[cam_of[i]].K();
  // A video's frames are ordered in time (sequential matching); photos are not (retrieval).
  bool video = true;
  for (const auto& f : frames) video &= f.from_video;
  const auto pairs_to_match = given_pairs ? *given_pairs : SelectPairs(feats, opt.matching, video);
  bool lens_known = false;
  for (const auto& c : cams) lens_known |= c.HasLens();
  ClassicalMatchingPlan plan;
  plan.cams = std::move(cams);
  plan.cam_of = std::move(cam_of);
  plan.focal_known = focal_known;
  plan.per_frame_camera = per_frame_camera;
  plan.K = std::move(K);
  plan.pairs = pairs_to_match;
  plan.lens_known = lens_known;
  return plan;
}

std::vector<ImageFeatures> ClassicalMatchingPlan::MatchingFeatures(const std::vector<ImageFeatures>& feats) const {
  return lens_known ? PinholeFeatures(feats, cams, cam_of) : feats;
}

std::vector<VerifiedPair> ClassicalMatchingPlan::Match(const std::vector<ImageFeatures>& matching_features, const std::vector<std::pair<int, int>>& some_pairs,
                                                       const MatchingOptions& opt) const {
  return MatchAndVerify(matching_features, some_pairs, K, focal_known, opt);
}

namespace {

// Every frame's features, in parallel with progress (a frame without pixels loads its image).
std::vector<ImageFeatures> ExtractEveryFrame(const std::vector<Frame>& frames, const FeatureOptions& fo, const char* label) {
  const int n = int(frames.size());
  std::vector<ImageFeatures> feats(n);
  Progress prog(label, n);
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < n; ++i) {
    feats[i] = ExtractFeatures(frames[i].image.empty() ? LoadFrameImage(frames[i]) : frames[i].image, fo);
    prog.Tick();
  }
  return feats;
}

// Wide-baseline views of weak texture (a dozen views on a ring around a matte object) verify
// only their immediate neighbours with plain SIFT: every track spans two views, and the model
// can slide along the ring's shallow directions with almost no change in reprojection error.
// Affine-adapted, domain-size-pooled descriptors still match views 40-60 deg apart, and more
// keypoints (half the per-image budget rather than the texture target) give them more to match.
// Only small exhaustive sets (where every pair is tried, so the counts compare like for like),
// and only when the plain graph is about a chain of neighbours (fewer than 3 verified partners
// per view by default): where views already link further, the covariant matches are not worth
// their noise: on templeSparseRing (3.9 partners per view) they add 3 pairs and move the
// cameras 1.5 -> 2.2 mm. The richer pair graph wins; a tie keeps the plain features.
bool RetryWithCovariantFeatures(const std::vector<Frame>& frames, const ClassicalOptions& opt, const ClassicalMatchingPlan& plan,
                                std::vector<ImageFeatures>* feats, std::vector<VerifiedPair>* verified) {
  const int n = int(frames.size());
  const double degree = 2.0 * verified->size() / std::max(n, 1);
  if (!opt.features.covariant_retry || !IsExhaustive(opt.matching, n) || degree >= opt.features.covariant_retry_below_degree ||
      verified->size() >= plan.pairs.size())  // every pair already verified: nothing to gain
    return false;
  FeatureOptions fo = opt.features;
  fo.estimate_affine_shape = fo.domain_size_pooling = true;
  // The retry's sets are a few dozen views at most, each linked to fewer than three others: a
  // larger budget than the first pass's buys correspondences on the few pairs there are (on the
  // Robovision capture that retries, 8000 -> 16000 keypoints moved the cameras 2.26 -> 1.51 mm).
  // Only with known focal lengths, as the model-guided pass below: with a self-calibrated focal
  // the mapper's registrations, not the pairs, are what limits such a set, and there the same
  // capture's models came apart (4 of 12 frames against 10 of 12 with the first pass's budget;
  // its verified pairs were the same neighbours and views two apart either way).
  if (plan.focal_known) fo.max_features = opt.features.covariant_retry_max_features;
  fo.min_features_per_megapixel = std::numeric_limits<double>::infinity();  // target: max_features / 2
  std::vector<ImageFeatures> covariant = ExtractEveryFrame(frames, fo, "covariant features");
  std::vector<VerifiedPair> v = plan.Match(plan.MatchingFeatures(covariant), plan.pairs, opt.matching);
  const bool better = v.size() > verified->size();
  spdlog::info("classical: {:.1f} verified pairs per view; with affine-covariant DSP-SIFT {} of {} pairs verified ({})", degree, v.size(),
               plan.pairs.size(), better ? "kept" : "plain SIFT kept");
  if (!better) return false;
  *feats = std::move(covariant);
  *verified = std::move(v);
  return true;
}

}  // namespace

Prediction RunClassicalSparse(const std::vector<Frame>& frames, const ClassicalOptions& opt, const KnownIntrinsics* known_intrinsics,
                              ClassicalReport* report, const std::vector<Pose>* known_poses, ClassicalSparseInputs* inputs) {
  const auto t0 = std::chrono::steady_clock::now();
  const int n = int(frames.size());
  if (n < 2) Fail("", "the classical core needs at least 2 frames, got " + std::to_string(n), "add more overlapping images");
  std::vector<ImageFeatures> feats;
  if (inputs) {
    if (int(inputs->features.size()) != n) Fail("classical core", "was given features of " + std::to_string(inputs->features.size()) + " frames for " + std::to_string(n), "re-run the features units");
    feats = std::move(inputs->features);
  } else {
    feats = ExtractEveryFrame(frames, opt.features, "features");
  }
  int textured = 0;
  for (int i = 0; i < n; ++i) {
    textured += feats[i].keypoints.size() >= 100;
    spdlog::debug("features: {} keypoints in {} (contrast threshold {:.4g})", feats[i].keypoints.size(), frames[i].name, feats[i].contrast_threshold);
  }
  if (textured < 2) Fail("", "fewer than 2 frames have enough texture for features (" + std::to_string(textured) + " of " + std::to_string(n) + ")",
                         "give textured, focused photos");

  ClassicalMatchingPlan plan = inputs ? std::move(inputs->plan) : PlanClassicalMatching(frames, opt, known_intrinsics, feats);
  std::vector<SfmCamera>& cams = plan.cams;
  const std::vector<int>& cam_of = plan.cam_of;
  const bool focal_known = plan.focal_known, per_frame_camera = plan.per_frame_camera;
  const auto& pairs_to_match = plan.pairs;
  const auto t_feat = std::chrono::steady_clock::now();
  std::vector<VerifiedPair> verified = inputs ? std::move(inputs->verified) : plan.Match(plan.MatchingFeatures(feats), pairs_to_match, opt.matching);
  spdlog::info("classical: {} of {} pairs verified", verified.size(), pairs_to_match.size());
  bool covariant = opt.features.estimate_affine_shape || opt.features.domain_size_pooling;
  if (!covariant && !known_poses) covariant = RetryWithCovariantFeatures(frames, opt, plan, &feats, &verified);
  const double f_initial = cams[0].f;
  if (opt.self_calibrate && !focal_known && !per_frame_camera && !verified.empty()) {
    const double side = std::max(frames[0].width, frames[0].height);
    const double f = EstimateFocalFromFundamentals(verified, cams[0].cx, cams[0].cy, 0.3 * side, 6.0 * side);
    if (f > 0) {
      spdlog::info("classical: self-calibrated focal {:.1f} px (prior {:.1f})", f, cams[0].f);
      cams[0].f = f;
    }
  }
  const auto t_match = std::chrono::steady_clock::now();
  spdlog::info("classical: features {:.1f} s, matching {:.1f} s", std::chrono::duration<double>(t_feat - t0).count(),
               std::chrono::duration<double>(t_match - t_feat).count());
  MapperOptions mo = opt.mapper;
  if (known_intrinsics && !opt.refine_intrinsics) {
    mo.refine_focal = false;
    mo.refine_principal_point = false;
    mo.refine_lens = false;
  }
  std::vector<std::string> names;
  for (const auto& f : frames) names.push_back(f.name);
  MapperReport mrep;
  if (known_poses && (!known_intrinsics || int(known_poses->size()) != n))
    Fail("--poses", "needs the intrinsics too and one pose per frame", "give a model with cameras, or --intrinsics");
  SfmReconstruction rec = known_poses ? TriangulateWithKnownPoses(feats, verified, cams, cam_of, *known_poses, mo, &mrep)
                                      : RunIncrementalMapper(feats, verified, cams, cam_of, mo, names, &mrep);
  if (mrep.registered < 2) Fail("", "structure from motion registered fewer than 2 frames", "give more overlapping images");
  // A second pass with the pairs the first model says should match (small exhaustive sets, where
  // every link around the views counts). Kept only when it registers as many frames, passes the
  // checks and does not raise the reprojection error much. Only with known focal lengths: with a
  // self-calibrated focal the model's epipolar lines are looser, and on templeSparseRing the
  // extra pairs moved the cameras 1.4 -> 1.8 mm.
  ModelCheck check = CheckModel(rec, mo, names);
  int model_guided_pairs = 0;
  if (opt.matching.model_guided && focal_known && IsExhaustive(opt.matching, n) && !known_poses && check.ok) {
    std::vector<cv::Size> sizes;
    for (const auto& f : frames) sizes.emplace_back(f.width, f.height);
    std::vector<ImageFeatures> pinhole = feats;
    for (int i = 0; i < n; ++i) pinhole[i].keypoints = rec.undistorted[i];
    std::vector<VerifiedPair> extra = ModelGuidedPairs(pinhole, sizes, rec, verified, opt.matching);
    if (!extra.empty()) {
      const int added = int(extra.size());
      std::vector<VerifiedPair> all = verified;
      for (auto& e : extra) all.push_back(std::move(e));
      try {
        MapperReport mrep2;
        SfmReconstruction rec2 = ExtendModel(feats, all, rec, cam_of, mo, names, &mrep2);
        const ModelCheck check2 = CheckModel(rec2, mo, names);
        const bool better = mrep2.registered >= mrep.registered && check2.ok && mrep2.final_rmse_px <= 1.5 * mrep.final_rmse_px + 0.1;
        spdlog::info("classical: model-guided second pass: {} frames, {} points, RMSE {:.3f} px ({} first pass: {} frames, {} points, {:.3f} px)",
                     mrep2.registered, mrep2.points, mrep2.final_rmse_px, better ? "kept over the" : "dropped for the", mrep.registered, mrep.points,
                     mrep.final_rmse_px);
        if (better) {
          model_guided_pairs = added;
          rec = std::move(rec2);
          mrep = mrep2;
          check = check2;
        }
      } catch (const Error& e) {
        spdlog::info("classical: model-guided second pass failed ({}); the first model stays", e.what());
      }
    }
  }
  if (!check.ok)
    Fail("", "the sparse model fails its checks: " + check.reason,
         "give more overlapping views or --intrinsics (the thresholds are --Mapper.check_*)");
  const auto t1 = std::chrono::steady_clock::now();

  Prediction pred;
  pred.core = "classical";
  pred.metric_scale = 1.0;
  pred.scale_is_metric = false;
  pred.frames.resize(n);
  for (int i = 0; i < n; ++i) {
    auto& fp = pred.frames[i];
    fp.name = frames[i].name;
    fp.original_width = frames[i].width;
    fp.original_height = frames[i].height;
    fp.registered = rec.images[i].registered;
    if (!fp.registered) continue;
    fp.intrinsics = rec.CameraOf(i).ToIntrinsics(frames[i].width, frames[i].height);
    fp.pose = Pose::FromWorldToCamera(rec.images[i].q.toRotationMatrix(), rec.images[i].t);
  }
  // Sparse model with multi-view tracks, for export and refinement.
  pred.sparse.keypoints = rec.keypoints;
  for (const auto& tr : rec.tracks) {
    if (!tr.triangulated) continue;
    SparsePoint sp;
    sp.xyz = tr.X;
    sp.track = tr.observations;
    double err = 0;
    cv::Vec3d col(0, 0, 0);
    for (const auto& o : tr.observations) {
      double z;
      err += (ProjectPoint(rec, o.frame, tr.X, &z) - rec.keypoints[o.frame][o.keypoint]).norm();
      col += cv::Vec3d(feats[o.frame].colors[o.keypoint]);
    }
    sp.error = err / tr.observations.size();
    col /= double(tr.observations.size());
    sp.rgb = {uint8_t(col[0]), uint8_t(col[1]), uint8_t(col[2])};
    pred.sparse.points.push_back(std::move(sp));
  }
  if (report) {
    report->registered = mrep.registered;
    report->unregistered.clear();
    for (int i : mrep.unregistered) report->unregistered.push_back(names[i]);
    report->focal_initial = f_initial;
    report->focal_final = rec.cameras[0].f;
    for (const auto& c : rec.cameras) report->lens.push_back({c.lens[0], c.lens[1], c.lens[2], c.lens[3]});
    report->reprojection_rmse_px = mrep.final_rmse_px;
    report->points = mrep.points;
    report->mean_track_length = mrep.mean_track_length;
    report->seconds_sparse = std::chrono::duration<double>(t1 - t0).count();
    for (int i = 0; i < n; ++i) report->features_per_image[frames[i].name] = int(feats[i].keypoints.size());
    report->model_guided_pairs = model_guided_pairs;
    report->covariant_features = covariant;
  }
  if (!mrep.unregistered.empty()) {
    std::string missing;
    for (int i : mrep.unregistered) missing += (missing.empty() ? "" : ", ") + names[i];
    spdlog::warn("partial model: {} of {} frames registered; missing: {}", mrep.registered, n, missing);
  }
  return pred;
}

int RunClassicalDense(const std::vector<Frame>& frames, const ClassicalOptions& opt, Prediction& pred, ClassicalReport* report,
                      const std::string& unit_dir, const PatchMatchUnit* only) {
  if (!opt.dense) return 0;
  const auto t1 = std::chrono::steady_clock::now();
  const std::vector<cv::Mat> priors = opt.mvs.depth_prior.empty() ? std::vector<cv::Mat>{} : LoadDepthPriors(opt.mvs.depth_prior, frames);
  const int reused = RunPatchMatchThroughLens(frames, opt.mvs, pred, priors, unit_dir, only);
  if (report && !only) {
    report->seconds_dense = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
    report->dense_units_reused = reused;
  }
  return reused;
}

Prediction RunClassicalCore(const std::vector<Frame>& frames, const ClassicalOptions& opt, const KnownIntrinsics* known_intrinsics,
                            ClassicalReport* report, const std::vector<Pose>* known_poses, const std::string& unit_dir) {
  Prediction pred = RunClassicalSparse(frames, opt, known_intrinsics, report, known_poses);
  RunClassicalDense(frames, opt, pred, report, unit_dir);
  return pred;
}

}  // namespace dage
