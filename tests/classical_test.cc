// The classical core on synthetic scenes, on the shared real sets, and on degenerate input.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <set>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "datasets/loaders.h"
#include "datasets/synthetic_scene.h"
#include "base/error.h"
#include "stages/core/classical/classical_core.h"
#include "stages/core/classical/features.h"
#include "stages/core/classical/incremental_mapper.h"
#include "stages/core/classical/matching.h"
#include "stages/core/classical/model_guided_matching.h"
#include "stages/core/classical/patch_match.h"
#include "stages/core/classical_units.h"
#include "stages/eval/metrics.h"
#include "stages/ingest/ingest.h"
#include "datasets/intrinsics_spec.h"
#include "export/ply_io.h"
#include "fusion/cloud_ops.h"
#include "scene/json_utils.h"
#include "base/json_file.h"
#include "tests/test_util.h"

using namespace dage;
namespace fs = std::filesystem;

namespace {

std::vector<Frame> FramesFromGroundTruth(const GroundTruth& gt) {
  std::vector<Frame> out;
  for (size_t i = 0; i < gt.size(); ++i) {
    Frame f;
    f.name = gt.names[i];
    f.image = cv::imread(gt.image_paths[i], cv::IMREAD_COLOR);
    cv::cvtColor(f.image, f.image, cv::COLOR_BGR2RGB);
    f.width = f.image.cols;
    f.height = f.image.rows;
    out.push_back(f);
  }
  return out;
}

TrajectoryMetrics PoseErrors(const Prediction& p, const GroundTruth& gt, int* registered) {
  std::vector<Pose> est, ref;
  *registered = 0;
  for (size_t i = 0; i < p.frames.size(); ++i) {
    if (!p.frames[i].registered) continue;
    ++*registered;
    est.push_back(p.frames[i].pose);
    ref.push_back(gt.poses[gt.Find(p.frames[i].name)]);
  }
  return EvaluateTrajectory(est, ref, true);
}

std::string CoreError(const std::vector<Frame>& frames, ClassicalOptions opt = {}) {
  opt.dense = false;
  try {
    RunClassicalCore(frames, opt, nullptr, nullptr);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

// Per-frame depth (z of the pointmap) where the confidence is positive, 0 elsewhere.
std::vector<cv::Mat> DepthMaps(const Prediction& p) {
  std::vector<cv::Mat> out;
  for (const auto& f : p.frames) {
    cv::Mat d(f.points.size(), CV_32F, cv::Scalar(0));
    for (int y = 0; y < d.rows; ++y)
      for (int x = 0; x < d.cols; ++x)
        if (f.confidence.at<float>(y, x) > 0) d.at<float>(y, x) = f.points.at<cv::Vec3f>(y, x)[2];
    out.push_back(d);
  }
  return out;
}

// Keypoint positions are unbiased: a feature at x in an image is at W-1-x in the image rotated
// by 180 degrees, so the mean of x + x' - (W-1) over matched features is twice the systematic
// offset (OpenCV's own is +0.25 px per axis). Checked at full size and through the downscale.
double MeanKeypointBias(const cv::Mat& rgb, int max_image_size, bool covariant = false) {
  FeatureOptions fo;
  fo.max_image_size = max_image_size;
  fo.estimate_affine_shape = fo.domain_size_pooling = covariant;
  cv::Mat flipped;
  cv::flip(rgb, flipped, -1);
  const ImageFeatures a = ExtractFeatures(rgb, fo), b = ExtractFeatures(flipped, fo);
  cv::BFMatcher matcher(cv::NORM_L2, true);
  std::vector<cv::DMatch> matches;
  matcher.match(a.descriptors, b.descriptors, matches);
  double sum = 0;
  int n = 0;
  for (const auto& m : matches) {
    const Eigen::Vector2d e = a.keypoints[m.queryIdx] + b.keypoints[m.trainIdx] - Eigen::Vector2d(rgb.cols - 1, rgb.rows - 1);
    if (e.cwiseAbs().maxCoeff() > 2.0) continue;  // a wrong match
    sum += 0.25 * (e.x() + e.y());
    ++n;
  }
  EXPECT_GT(n, 200) << "too few flip matches to measure the bias";
  return n ? sum / n : 1e9;
}

TEST(ClassicalMatching, RingPairsCloseTheSeam) {
  std::vector<ImageFeatures> feats(12);
  MatchingOptions mo;
  mo.mode = "ring";
  mo.sequential_window = 2;
  const auto pairs = SelectPairs(feats, mo);
  EXPECT_EQ(pairs.size(), 24u);  // each of 12 views with 2 on either side, every pair once
  const std::set<std::pair<int, int>> have(pairs.begin(), pairs.end());
  EXPECT_TRUE(have.count({0, 11}) && have.count({10, 11}) && have.count({0, 10}) && have.count({1, 11}));
  EXPECT_FALSE(have.count({0, 3}));
}

// An unordered collection: 60 frames of a walk around the room in shuffled order. Retrieval
// (vocabulary tree, 10 neighbours) must choose pairs that really overlap, for every frame, at a
// fraction of the exhaustive pairs.
TEST(ClassicalMatching, RetrievalFindsOverlappingPairsInAShuffledCollection) {
  const SyntheticOptions so = RoomWalk(60);
  const SyntheticScene sc = GenerateSyntheticScene(so);
  std::vector<int> order(so.num_frames);
  for (int i = 0; i < so.num_frames; ++i) order[i] = (i * 37 + 5) % so.num_frames;
  FeatureOptions fo;
  fo.max_features = 2000;
  std::vector<ImageFeatures> feats(so.num_frames);
  for (int i = 0; i < so.num_frames; ++i) feats[i] = ExtractFeatures(sc.images[order[i]], fo);
  MatchingOptions mo;
  mo.retrieval_neighbours = 10;
  ASSERT_EQ(MatchingModeFor(mo, so.num_frames, false), "retrieval");
  EXPECT_EQ(MatchingModeFor(mo, so.num_frames, true), "sequential");  // a video's frames are ordered
  const auto pairs = SelectPairs(feats, mo, false);
  const auto verified = MatchAndVerify(feats, pairs, std::vector<Eigen::Matrix3d>(so.num_frames, sc.intrinsics.K()), true, mo);
  std::vector<int> degree(so.num_frames, 0);
  for (const auto& v : verified) ++degree[v.i], ++degree[v.j];
  const int isolated = int(std::count(degree.begin(), degree.end(), 0));
  std::printf("[ retrieval ] %zu candidate pairs of %d, %zu verified, %d frames without a verified pair\n", pairs.size(),
              so.num_frames * (so.num_frames - 1) / 2, verified.size(), isolated);
  EXPECT_LE(pairs.size(), size_t(so.num_frames * mo.retrieval_neighbours));
  EXPECT_GE(double(verified.size()) / pairs.size(), 0.8);
  EXPECT_EQ(isolated, 0);
}

TEST(ClassicalFeatures, KeypointPositionsHaveNoSystematicOffset) {
  const auto& sc = test::CachedScene(640, 480, 6);
  const double full = MeanKeypointBias(sc.images[0], 4000), down = MeanKeypointBias(sc.images[0], 400);
  EXPECT_LT(std::abs(full), 0.02) << "mean keypoint offset " << full << " px at full size";
  EXPECT_LT(std::abs(down), 0.03) << "mean keypoint offset " << down << " px through a 0.625x downscale";
}

// The same for the affine-covariant extractor (VLFeat), whose pixel convention is its own.
TEST(ClassicalFeatures, CovariantKeypointPositionsHaveNoSystematicOffset) {
  const auto& sc = test::CachedScene(640, 480, 6);
  const double full = MeanKeypointBias(sc.images[0], 4000, true), down = MeanKeypointBias(sc.images[0], 400, true);
  EXPECT_LT(std::abs(full), 0.02) << "mean keypoint offset " << full << " px at full size";
  EXPECT_LT(std::abs(down), 0.03) << "mean keypoint offset " << down << " px through a 0.625x downscale";
}

// The speckle filter removes small islands of disagreeing depth and keeps connected surfaces,
// including slanted ones whose depth drifts across the region and large separate regions.
TEST(ClassicalMvs, SpeckleFilterDropsSmallIslandsOnly) {
  cv::Mat pts(80, 100, CV_32FC3), conf(80, 100, CV_32F, cv::Scalar(1));
  for (int y = 0; y < 80; ++y)
    for (int x = 0; x < 100; ++x) pts.at<cv::Vec3f>(y, x) = cv::Vec3f(0, 0, 2.f + 0.01f * x);  // slanted plane
  auto fill = [&](int x0, int y0, int s, float z) {
    for (int y = y0; y < y0 + s; ++y)
      for (int x = x0; x < x0 + s; ++x) pts.at<cv::Vec3f>(y, x)[2] = z;
  };
  fill(10, 10, 5, 5.f);   // 25-pixel island
  fill(50, 5, 1, 6.f);    // one pixel
  fill(60, 40, 20, 9.f);  // 400-pixel region: a real surface
  RemoveDepthSpeckles(pts, conf, 100, 0.05);
  EXPECT_EQ(conf.at<float>(12, 12), 0.f);
  EXPECT_TRUE(std::isnan(pts.at<cv::Vec3f>(12, 12)[2]));
  EXPECT_EQ(conf.at<float>(5, 50), 0.f);
  EXPECT_EQ(conf.at<float>(50, 70), 1.f);
  EXPECT_EQ(conf.at<float>(70, 5), 1.f);
  EXPECT_EQ(conf.at<float>(0, 99), 1.f);
  EXPECT_EQ(cv::countNonZero(conf), 8000 - 25 - 1);
}

TEST(ClassicalSynthetic, PosesAndDenseDepth) {
  const auto& sc = test::CachedScene(320, 240, 10);
  const GroundTruth gt = LoadGroundTruth(test::CachedSceneDir(320, 240, 10));
  ClassicalOptions opt;
  ClassicalReport rep;
  const Prediction p = RunClassicalCore(test::FramesFromImages(sc.images), opt, nullptr, &rep);
  int reg = 0;
  const auto tm = PoseErrors(p, gt, &reg);
  EXPECT_EQ(reg, 10);
  EXPECT_LT(tm.ate_rmse, 0.005 * sc.Extent()) << "ATE " << tm.ate_rmse << " extent " << sc.Extent();
  EXPECT_LT(std::abs(rep.focal_final - sc.intrinsics.fx) / sc.intrinsics.fx, 0.01) << "focal " << rep.focal_final;
  const std::vector<cv::Mat> pd = DepthMaps(p), gd = sc.depth;
  const auto dm = EvaluateDepth(pd, gd, false, 1.25);
  std::printf("[ synthetic dense ] ATE %.5f of the extent, AbsRel %.4f, coverage %.4f\n", tm.ate_rmse / sc.Extent(), dm.abs_rel, dm.coverage);
  RecordProperty("abs_rel", std::to_string(dm.abs_rel));
  RecordProperty("coverage", std::to_string(dm.coverage));
  EXPECT_LT(dm.abs_rel, 0.02);
  EXPECT_GE(dm.coverage, 0.80);
}

// A closed ring of 12 views at one height (30 degree steps), focal unknown: the principal point
// is refined in the last adjustment but cy trades against a common tilt of every camera there,
// so without its prior the cameras came out tilted by 5 degrees with their centres right.
TEST(ClassicalSynthetic, RingAtOneHeightKeepsItsOrientation) {
  SyntheticOptions so;
  so.num_frames = 12;
  so.orbit_arc_deg = 330;
  const SyntheticScene sc = GenerateSyntheticScene(so);
  ClassicalOptions opt;
  opt.dense = false;
  ClassicalReport rep;
  const Prediction p = RunClassicalCore(test::FramesFromImages(sc.images), opt, nullptr, &rep);
  std::vector<Pose> est;
  for (const auto& f : p.frames) est.push_back(f.pose);
  ASSERT_EQ(rep.registered, 12);
  const auto tm = EvaluateTrajectory(est, sc.poses, true);
  std::printf("[ ring ] centre RMSE %.5f of the extent, rotation error %.3f deg\n", tm.ate_rmse / sc.Extent(), tm.rotation_error_mean_deg);
  EXPECT_LT(tm.rotation_error_mean_deg, 0.2);
  EXPECT_LT(tm.ate_rmse, 0.002 * sc.Extent());
  EXPECT_NEAR(p.frames[0].intrinsics.cy, sc.intrinsics.cy, 5.0);
}

// A user's collection: two cameras of different sizes, focal lengths and lenses (COLMAP's
// SIMPLE_RADIAL, one barrel, one pincushion), frames in no order and with names that say
// nothing. Every frame must register, the centres and the lens coefficients come out right, and
// the dense maps (computed on undistorted images) stay aligned with the frames' own pixels.
TEST(ClassicalSynthetic, TwoCamerasWithLensDistortionInNoOrder) {
  SyntheticOptions so;
  so.num_frames = 16;
  so.orbit_arc_deg = 120;
  so.distortion = DistortionModel::kSimpleRadial;
  so.distortion_params = {-0.12};
  so.second_camera_every = 3;
  so.second_width = 480;
  so.second_height = 360;
  so.second_focal = 430;
  so.second_distortion_params = {0.06};
  const SyntheticScene sc = GenerateSyntheticScene(so);
  // Shuffled order, opaque names, one camera id per image size (as ingest groups them).
  std::vector<int> order(so.num_frames);
  for (int i = 0; i < so.num_frames; ++i) order[i] = (i * 7 + 3) % so.num_frames;
  std::vector<Frame> frames;
  for (int k : order) {
    Frame f;
    char name[32];
    std::snprintf(name, sizeof name, "IMG_%04d.png", (k * 37 + 11) % 97);
    f.name = name;
    f.image = sc.images[k];
    f.width = f.image.cols;
    f.height = f.image.rows;
    f.camera_id = f.width == so.width ? 0 : 1;
    frames.push_back(f);
  }
  ClassicalOptions opt;
  opt.mvs.max_side = 320;
  ClassicalReport rep;
  const Prediction p = RunClassicalCore(frames, opt, nullptr, &rep);
  ASSERT_EQ(rep.registered, so.num_frames);
  std::vector<Pose> est, ref;
  double worst_k1 = 0;
  for (size_t i = 0; i < frames.size(); ++i) {
    est.push_back(p.frames[i].pose);
    ref.push_back(sc.poses[order[i]]);
    const Intrinsics& truth = sc.frame_intrinsics[order[i]];
    ASSERT_EQ(p.frames[i].intrinsics.distortion, DistortionModel::kSimpleRadial);
    worst_k1 = std::max(worst_k1, std::abs(p.frames[i].intrinsics.distortion_params[0] / truth.distortion_params[0] - 1));
  }
  const auto tm = EvaluateTrajectory(est, ref, true);
  std::vector<cv::Mat> pd = DepthMaps(p), gd(frames.size());
  for (size_t i = 0; i < frames.size(); ++i) cv::resize(sc.depth[order[i]], gd[i], pd[i].size(), 0, 0, cv::INTER_NEAREST);
  const auto dm = EvaluateDepth(pd, gd, false, 1.25);
  std::printf("[ two cameras, lens ] centre RMSE %.5f of the extent, k1 %.4f / %.4f (truth -0.12 / 0.06), worst k1 error %.2f %%, "
              "RMSE %.3f px, dense AbsRel %.4f, coverage %.3f\n",
              tm.ate_rmse / sc.Extent(), rep.lens[0][0], rep.lens.size() > 1 ? rep.lens[1][0] : 0.0, 100 * worst_k1, rep.reprojection_rmse_px,
              dm.abs_rel, dm.coverage);
  EXPECT_LT(tm.ate_rmse, 0.002 * sc.Extent());
  EXPECT_LT(worst_k1, 0.05);
  EXPECT_LT(rep.reprojection_rmse_px, 0.5);
  EXPECT_LT(dm.abs_rel, 0.03);
  EXPECT_GT(dm.coverage, 0.6);
}

// Known poses (COLMAP's point_triangulator): the poses come out as given, and the sparse and
// dense geometry lies on the scene's surface.
// A dense capture (a video walked slowly): the pairs with the most matches are neighbours a
// degree apart, too close to start a model from. With only those few tried first, the mapper
// must go on to the pairs whose matches no homography explains (the wide ones) and register
// everything; without that second ranking the same options find no initial pair.
TEST(ClassicalSynthetic, ADenseCaptureStartsFromAWideBaselinePair) {
  SyntheticOptions so;
  so.width = 320; so.height = 240; so.focal = 262.5;
  so.num_frames = 20;
  so.orbit_arc_deg = 19;  // one degree between neighbours; init_min_angle_deg is 4
  const SyntheticScene sc = GenerateSyntheticScene(so);
  ClassicalOptions opt;
  opt.dense = false;
  opt.mapper.init_candidates = 10;  // the ten best-connected pairs: neighbours one or two frames apart
  ClassicalOptions narrow = opt;
  narrow.mapper.init_wide_candidates = 0;
  const std::string e = CoreError(test::FramesFromImages(sc.images), narrow);
  EXPECT_NE(e.find("parallax"), std::string::npos) << e;
  ClassicalReport rep;
  const Prediction p = RunClassicalCore(test::FramesFromImages(sc.images), opt, nullptr, &rep);
  ASSERT_EQ(rep.registered, 20);
  std::vector<Pose> est;
  for (const auto& f : p.frames) est.push_back(f.pose);
  const auto tm = EvaluateTrajectory(est, sc.poses, true);
  std::printf("[ dense capture ] centre RMSE %.5f of the extent, rotation error %.3f deg\n", tm.ate_rmse / sc.Extent(), tm.rotation_error_mean_deg);
  EXPECT_LT(tm.ate_rmse, 0.005 * sc.Extent());
  EXPECT_LT(tm.rotation_error_mean_deg, 0.3);
}

TEST(ClassicalSynthetic, KnownPosesAreKeptAndTriangulated) {
  const auto& sc = test::CachedScene(320, 240, 10);
  const GroundTruth gt = LoadGroundTruth(test::CachedSceneDir(320, 240, 10));
  ClassicalOptions opt;
  ClassicalReport rep;
  const KnownIntrinsics known = KnownIntrinsics::Shared(gt.intrinsics[0]);
  const Prediction p = RunClassicalCore(test::FramesFromImages(sc.images), opt, &known, &rep, &gt.poses);
  ASSERT_EQ(rep.registered, 10);
  for (size_t i = 0; i < p.frames.size(); ++i) {
    EXPECT_LT((p.frames[i].pose.t - gt.poses[i].t).norm(), 1e-9);
    EXPECT_LT((p.frames[i].pose.R - gt.poses[i].R).norm(), 1e-9);
  }
  EXPECT_GT(rep.points, 500);
  EXPECT_LT(rep.reprojection_rmse_px, 1.0);
  // Sparse points on the surface: distance to the GT surface samples.
  std::vector<Eigen::Vector3f> sparse;
  for (const auto& sp : p.sparse.points) sparse.push_back(sp.xyz.cast<float>());
  const NearestNeighbours nn(sc.surface.points);
  std::vector<float> dist;
  for (const auto& x : sparse) {
    float d;
    nn.Nearest(x, &d);
    dist.push_back(d / float(sc.Extent()));
  }
  std::sort(dist.begin(), dist.end());
  std::printf("[ known poses ] sparse distance to the surface / extent: median %.5f, 90 %% %.5f\n", dist[dist.size() / 2], dist[dist.size() * 9 / 10]);
  EXPECT_LT(dist[dist.size() / 2], 0.002);  // the surface samples are 1 cm apart, about 0.001 of the extent
  EXPECT_LT(dist[dist.size() * 9 / 10], 0.005);
  const auto dm = EvaluateDepth(DepthMaps(p), sc.depth, false, 1.25);
  std::printf("[ known poses ] %d points, RMSE %.3f px, dense AbsRel %.4f, coverage %.4f\n", rep.points, rep.reprojection_rmse_px, dm.abs_rel,
              dm.coverage);
  EXPECT_LT(dm.abs_rel, 0.02);
  EXPECT_LT(std::abs(dm.scale - 1), 0.01);  // the given poses fix the scale
  EXPECT_GE(dm.coverage, 0.80);
}

namespace {

// Of a pair's matches, those whose first keypoint has ground-truth depth (total) and, of those,
// the ones whose partner lies within 3 px of where that depth sends it (good). round_pixel:
// the depth is read at the nearest pixel, else at the truncated coordinates.
void CountMatchesOnTruth(const SyntheticScene& sc, const std::vector<ImageFeatures>& feats, const VerifiedPair& v, bool round_pixel, size_t* good,
                         size_t* total) {
  const Intrinsics& in = sc.intrinsics;
  for (auto [a, b] : v.matches) {
    const Eigen::Vector2d pa = feats[v.i].keypoints[a];
    const int px = round_pixel ? int(std::lround(pa.x())) : int(pa.x()), py = round_pixel ? int(std::lround(pa.y())) : int(pa.y());
    const float z = sc.depth[v.i].at<float>(py, px);
    if (!(z > 0)) continue;
    const Eigen::Vector3d Xc((pa.x() - in.cx) / in.fx * z, (pa.y() - in.cy) / in.fy * z, z);
    const Eigen::Vector3d Xj = sc.poses[v.j].WorldToCamera(sc.poses[v.i].CameraToWorld(Xc));
    const Eigen::Vector2d pj(in.fx * Xj.x() / Xj.z() + in.cx, in.fy * Xj.y() / Xj.z() + in.cy);
    *good += (pj - feats[v.j].keypoints[b]).norm() < 3.0;
    ++*total;
  }
}

}  // namespace

// Plain against affine-covariant DSP-SIFT on view pairs 45 degrees apart around the synthetic
// room: the covariant descriptors verify at least as many pairs and more matches in all, and
// those matches are right (the keypoint lands within 3 px of where the ground-truth depth sends
// its partner).
TEST(ClassicalFeatures, CovariantDescriptorsMatchMoreAcrossAWideViewChange) {
  SyntheticOptions so;
  so.num_frames = 4;
  so.orbit_arc_deg = 135;  // 45 degrees between neighbours
  so.texture_strength = 0.5;
  const SyntheticScene sc = GenerateSyntheticScene(so);
  const int n = so.num_frames;
  const std::vector<Eigen::Matrix3d> K(n, sc.intrinsics.K());
  std::vector<std::pair<int, int>> neighbours;
  for (int i = 0; i + 1 < n; ++i) neighbours.push_back({i, i + 1});
  MatchingOptions mo;
  size_t counts[2] = {0, 0}, pairs[2] = {0, 0};
  double right[2] = {0, 0};
  for (int covariant = 0; covariant < 2; ++covariant) {
    FeatureOptions fo;
    fo.estimate_affine_shape = fo.domain_size_pooling = covariant;
    std::vector<ImageFeatures> feats(n);
    for (int i = 0; i < n; ++i) feats[i] = ExtractFeatures(sc.images[i], fo);
    size_t good = 0, total = 0;
    const auto verified = MatchAndVerify(feats, neighbours, K, true, mo);
    for (const auto& v : verified) CountMatchesOnTruth(sc, feats, v, /*round_pixel=*/true, &good, &total);
    pairs[covariant] = verified.size();
    counts[covariant] = total;
    right[covariant] = total ? double(good) / total : 0;
  }
  std::printf("[ covariant ] 45 deg pairs: plain SIFT %zu pairs, %zu matches (%.3f right); covariant DSP-SIFT %zu pairs, %zu matches (%.3f right)\n",
              pairs[0], counts[0], right[0], pairs[1], counts[1], right[1]);
  EXPECT_GE(pairs[1], pairs[0]);
  EXPECT_GT(counts[1], counts[0]);
  EXPECT_GT(right[1], 0.9);
}

// The core's units of work: a matching unit reads the features of its block's images only
// (the pairs unit chose the candidate pairs from all of them), a unit whose images lack their
// features names the missing file, and the mapping unit, which recomputes the features that
// are missing and reads the matching blocks back, ends at the model a run with no units gives.
TEST(ClassicalUnits, AMatchingUnitReadsOnlyTheFeaturesOfItsBlock) {
  const auto& sc = test::CachedScene(320, 240, 10);
  const int n = int(sc.images.size());
  std::vector<Frame> frames(n);
  for (int i = 0; i < n; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "%05d.png", i);
    frames[i].name = name;
    frames[i].image = sc.images[i];
    frames[i].width = sc.images[i].cols;
    frames[i].height = sc.images[i].rows;
  }
  ClassicalOptions opt;
  opt.dense = false;
  opt.matching.mode = "sequential";
  opt.matching.sequential_window = 2;
  opt.matching.loop_candidates = 0;
  const KnownIntrinsics known = KnownIntrinsics::Shared(sc.intrinsics);
  test::TempDir t("classical-units");
  const std::string work = t.path();
  for (int i = 0; i < n; ++i) ClassicalFeaturesUnit(frames[i], opt, work, i);
  ClassicalPairsUnit(frames, opt, &known, work);
  // 17 pairs (each frame with the next two) in 5 blocks: block 0 holds (0,1), (0,2), (1,2).
  const int units = 5;
  for (int i = 3; i < n; ++i) std::filesystem::remove(work + "/features/" + std::to_string(i) + ".bin");
  EXPECT_NO_THROW(ClassicalMatchingUnit(frames, opt, &known, work, 0, units));
  try {
    ClassicalMatchingUnit(frames, opt, &known, work, units - 1, units);
    ADD_FAILURE() << "the last block matched without its images' features";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/features/"), std::string::npos) << e.what();
  }
  ClassicalReport rep;
  const Prediction from_units = ClassicalSparseUnit(frames, opt, &known, nullptr, work, units, &rep);
  EXPECT_EQ(rep.sparse_units_reused, 3 + 1);  // frames 0-2 and matching block 0
  const Prediction direct = RunClassicalCore(frames, opt, &known, nullptr);
  ASSERT_EQ(from_units.frames.size(), direct.frames.size());
  for (int i = 0; i < n; ++i) {
    ASSERT_EQ(from_units.frames[i].registered, direct.frames[i].registered) << i;
    if (!direct.frames[i].registered) continue;
    EXPECT_LT((from_units.frames[i].pose.t - direct.frames[i].pose.t).norm(), 1e-9) << i;
    EXPECT_LT((from_units.frames[i].pose.R - direct.frames[i].pose.R).norm(), 1e-9) << i;
  }
}

// Model-guided matching on exact geometry: with only neighbouring pairs verified, the pairs two
// steps apart that the model says are co-visible get matches along its epipolar lines, and those
// matches are right (the keypoint lands where the ground-truth depth sends its partner).
TEST(ClassicalSynthetic, ModelGuidedMatchingFindsCovisiblePairs) {
  const auto& sc = test::CachedScene(320, 240, 10);
  const int n = int(sc.images.size());
  std::vector<ImageFeatures> feats(n);
  for (int i = 0; i < n; ++i) feats[i] = ExtractFeatures(sc.images[i], FeatureOptions{});
  std::vector<Eigen::Matrix3d> K(n, sc.intrinsics.K());
  MatchingOptions mo;
  std::vector<std::pair<int, int>> neighbours;
  for (int i = 0; i + 1 < n; ++i) neighbours.push_back({i, i + 1});
  const auto verified = MatchAndVerify(feats, neighbours, K, true, mo);
  ASSERT_GE(verified.size(), size_t(n - 2));
  std::vector<SfmCamera> cams = {{sc.intrinsics.fx, sc.intrinsics.cx, sc.intrinsics.cy}};
  MapperReport mrep;
  const SfmReconstruction model = TriangulateWithKnownPoses(feats, verified, cams, std::vector<int>(n, 0), sc.poses, MapperOptions{}, &mrep);
  const std::vector<cv::Size> sizes(n, cv::Size(320, 240));
  const auto extra = ModelGuidedPairs(feats, sizes, model, verified, mo);
  int two_steps = 0;
  size_t good = 0, total = 0;
  for (const auto& v : extra) {
    EXPECT_GT(std::abs(v.j - v.i), 1) << "a verified pair came back";
    two_steps += v.j - v.i == 2;
    CountMatchesOnTruth(sc, feats, v, /*round_pixel=*/false, &good, &total);
  }
  std::printf("[ model-guided ] %zu pairs added (%d two steps apart), %zu of %zu matches within 3 px of the truth\n", extra.size(), two_steps, good,
              total);
  EXPECT_GE(two_steps, n / 2);
  ASSERT_GT(total, 200u);
  EXPECT_GT(double(good) / total, 0.9);
}

TEST(ClassicalReal, TempleSparseRing) {
  DAGE_REQUIRE_SHARED("datasets/templeSparseRing");
  const GroundTruth gt = LoadGroundTruth(test::SharedDir() + "/datasets/templeSparseRing");
  ClassicalOptions opt;
  opt.dense = false;
  const Prediction p = RunClassicalCore(FramesFromGroundTruth(gt), opt, nullptr, nullptr);
  int reg = 0;
  const auto tm = PoseErrors(p, gt, &reg);
  // COLMAP 3.8 on this machine: 13 of 16, 1.85 mm, 0.80 deg (see ../shared/datasets/README.md).
  EXPECT_GE(reg, 15);
  EXPECT_LE(tm.ate_rmse, 0.00185) << "ATE " << tm.ate_rmse;
  EXPECT_LE(tm.rotation_error_mean_deg, 0.8);
}

TEST(ClassicalReal, SevenScenesFiftyFramesWithGivenIntrinsics) {
  DAGE_REQUIRE_SHARED("datasets/7scenes-seq");
  SelectOptions sel;
  sel.every = 4;
  sel.with_depth = false;
  const GroundTruth gt = Load7Scenes(test::SharedDir() + "/datasets/7scenes-seq", sel);
  ASSERT_EQ(gt.size(), 50u);
  ClassicalOptions opt;
  opt.dense = false;
  const KnownIntrinsics known = KnownIntrinsics::Shared(gt.intrinsics[0]);
  const Prediction p = RunClassicalCore(FramesFromGroundTruth(gt), opt, &known, nullptr);
  int reg = 0;
  const auto tm = PoseErrors(p, gt, &reg);
  EXPECT_EQ(reg, 50);
  EXPECT_LT(tm.ate_rmse, 0.05) << "ATE " << tm.ate_rmse;
}

// All 200 frames in chunks of 40 (overlap 10) against one pass, through the dage command: every
// frame registered, and the chunked trajectory within 1.3x of the one pass's camera-centre RMSE.
// About 10 minutes; the core's time is measured by bench/seven_scenes_chunks.sh.
//   ./build/tests/classical_test --gtest_also_run_disabled_tests --gtest_filter='*SevenScenesInChunks*'
TEST(ClassicalReal, DISABLED_SevenScenesInChunksAgainstOnePass) {
  DAGE_REQUIRE_SHARED("datasets/7scenes-seq");
  const std::string data = test::SharedDir() + "/datasets/7scenes-seq";
  const std::string args = "reconstruct " + data + " --glob '*.color.jpg' --intrinsics 585,585,320,240 --gt " + data + " --sparse-only --mesh none -o ";
  test::TempDir chunked("seven-scenes-chunked"), one("seven-scenes-one-pass");
  std::string out;
  ASSERT_EQ(test::RunDage(args + (chunked / "ws") + " --chunk 40 --overlap 10", &out), 0) << out;
  ASSERT_EQ(test::RunDage(args + (one / "ws"), &out), 0) << out;
  const auto a = ReadJsonFile(chunked / "ws/eval/summary.json")["poses"], b = ReadJsonFile(one / "ws/eval/summary.json")["poses"];
  std::printf("7-Scenes 200 frames: RMSE in chunks %.4f m, one pass %.4f m\n", a["ate_rmse"].get<double>(), b["ate_rmse"].get<double>());
  EXPECT_EQ(a["registered"].get<int>(), 200);
  EXPECT_EQ(b["registered"].get<int>(), 200);
  EXPECT_LE(a["ate_rmse"].get<double>(), 1.3 * b["ate_rmse"].get<double>());
  EXPECT_EQ(ReadJsonFile(chunked / "ws/core/report.json")["chunk_graph"]["chunks"].size(), 7u);
}

// The Robovision rig captures: 12 grey, dark views on a ring around a small matte object, where
// COLMAP 3.8 with its defaults builds no model. The rig's intrinsics are given (read from the
// capture's HALCON files, as --intrinsics CAPTURE does); sparse only.
class ClassicalRobovision : public ::testing::TestWithParam<std::string> {};

TEST_P(ClassicalRobovision, RegistersTheRingWithRigIntrinsics) {
  const std::string rel = "datasets/robovision/" + GetParam();
  DAGE_REQUIRE_SHARED(rel);
  const std::string dir = test::SharedDir() + "/" + rel;
  const GroundTruth gt = LoadGroundTruth(dir);
  ASSERT_EQ(gt.size(), 12u);
  const KnownIntrinsics known = ParseKnownIntrinsics(dir);
  ClassicalOptions opt;
  opt.dense = false;
  ClassicalReport rep;
  const Prediction p = RunClassicalCore(FramesFromGroundTruth(gt), opt, &known, &rep);
  int reg = 0;
  const auto tm = PoseErrors(p, gt, &reg);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& pose : gt.poses) centroid += pose.t / double(gt.size());
  double radius = 0;
  for (const auto& pose : gt.poses) radius += (pose.t - centroid).norm() / double(gt.size());
  std::printf("[ robovision ] %s: %d/12 registered, centre RMSE %.2f mm = %.2f %% of the ring radius (%.1f mm), rotation %.2f deg, %s features\n",
              GetParam().c_str(), reg, 1000 * tm.ate_rmse, 100 * tm.ate_rmse / radius, 1000 * radius, tm.rotation_error_mean_deg,
              rep.covariant_features ? "covariant" : "plain");
  RecordProperty("registered", reg);
  RecordProperty("centre_rmse_rel_radius", std::to_string(tm.ate_rmse / radius));
  EXPECT_GE(reg, 10);
  EXPECT_LE(tm.ate_rmse, 0.01 * radius);
}

// With the rig's poses given (--poses CAPTURE), the whole pipeline makes a dense cloud that is
// scored against the capture's reference scan, cropped to the scan's bounding box plus 5 mm
// (a Tanks-and-Temples crop volume), at tau = 2 mm.
TEST_P(ClassicalRobovision, DenseCloudWithKnownPosesAgainstTheReferenceScan) {
  const std::string rel = "datasets/robovision/" + GetParam();
  DAGE_REQUIRE_SHARED(rel);
  const std::string dir = test::SharedDir() + "/" + rel;
  test::TempDir t("robovision_poses");
  const PointCloud ref = ReadPlyCloud(dir + "/reference.ply");
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e9f), hi = -lo;
  for (const auto& p : ref.points) { lo = lo.cwiseMin(p); hi = hi.cwiseMax(p); }
  lo.array() -= 0.005f;
  hi.array() += 0.005f;
  nlohmann::json crop = {{"class_name", "SelectionPolygonVolume"}, {"orthogonal_axis", "Y"}, {"axis_min", lo.y()}, {"axis_max", hi.y()},
                         {"bounding_polygon", {{lo.x(), 0, lo.z()}, {hi.x(), 0, lo.z()}, {hi.x(), 0, hi.z()}, {lo.x(), 0, hi.z()}}}};
  WriteJsonFile(t / "crop.json", crop);
  std::string out;
  const int rc = test::RunDage("reconstruct " + dir + " -o " + (t / "ws") + " --glob 'image_*.png' --poses " + dir + " --gt " + dir + " --gt-scan " +
                                   dir + "/reference.ply --crop " + (t / "crop.json") + " --units m --tau 0.002,0.001 --mesh none --format ply",
                               &out);
  ASSERT_EQ(rc, 0) << out;
  const auto s = ReadJsonFile(t / "ws/eval/summary.json");
  const auto& tnt = s["scan"]["tanks_and_temples"];
  ASSERT_EQ(tnt.size(), 2u);
  std::printf("[ robovision known poses ] %s: Tanks and Temples tau 2 mm P %.3f R %.3f F %.3f; tau 1 mm F %.3f\n", GetParam().c_str(),
              tnt[0]["precision"].get<double>(), tnt[0]["recall"].get<double>(), tnt[0]["fscore"].get<double>(), tnt[1]["fscore"].get<double>());
  RecordProperty("fscore_2mm", std::to_string(tnt[0]["fscore"].get<double>()));
  EXPECT_EQ(s["poses"]["registered"].get<int>(), 12);
  EXPECT_GE(tnt[0]["recall"].get<double>(), 0.95);
  EXPECT_GE(tnt[0]["fscore"].get<double>(), 0.75);
  EXPECT_TRUE(std::filesystem::exists(t / "ws/eval/recon_error.ply"));
}

INSTANTIATE_TEST_SUITE_P(Real, ClassicalRobovision, ::testing::Values("2016_10_24__17_44_40", "2016_10_25__12_57_06"),
                         [](const auto& info) { return "capture_" + info.param.substr(0, 10).replace(4, 1, "").replace(6, 1, ""); });

// Dense depth of the classical core on 7-Scenes frames (intrinsics given) against the raw Kinect
// depth, one median scale for the sequence, pixels where both are valid.
DepthMetrics SevenScenesDenseDepth(int every, int last) {
  SelectOptions sel;
  sel.every = every;
  sel.last = last;
  const GroundTruth gt = Load7Scenes(test::SharedDir() + "/datasets/7scenes-seq", sel);
  ClassicalOptions opt;
  const KnownIntrinsics known = KnownIntrinsics::Shared(gt.intrinsics[0]);
  const Prediction p = RunClassicalCore(FramesFromGroundTruth(gt), opt, &known, nullptr);
  for (size_t i = 0; i < p.frames.size(); ++i) EXPECT_TRUE(p.frames[i].registered) << gt.names[i];
  const std::vector<cv::Mat> pd = DepthMaps(p), gd = gt.depth;
  const auto dm = EvaluateDepth(pd, gd, false, 1.25);
  std::printf("[ 7scenes dense ] %zu frames: AbsRel %.4f, delta<1.25 %.4f, coverage %.4f\n", gt.size(), dm.abs_rel, dm.delta, dm.coverage);
  return dm;
}

// 8 frames (every 8th of the first 64): what the suite can afford (~2 min).
TEST(ClassicalReal, SevenScenesDenseDepthAgainstSensorDepth) {
  DAGE_REQUIRE_SHARED("datasets/7scenes-seq");
  const auto dm = SevenScenesDenseDepth(8, 63);
  RecordProperty("abs_rel", std::to_string(dm.abs_rel));
  RecordProperty("coverage", std::to_string(dm.coverage));
  // Measured 0.067 / 55 % on these 8 frames. The target bound (AbsRel <= 0.08 with >= 60 %
  // coverage) is for all 50 frames of every 4th, where each frame has closer sources (0.073 / 66 %,
  // the test below); 8 sparser frames see less, so the coverage bound here is 50 %.
  EXPECT_LE(dm.abs_rel, 0.08);
  EXPECT_GE(dm.coverage, 0.50);
}

// The target figure on all 50 frames (the slow tier: ctest -L slow); ~17 min on 2 cores, so not part of the default suite:
//   ./build/tests/classical_test --gtest_also_run_disabled_tests --gtest_filter='*FiftyFramesDense*'
TEST(ClassicalReal, DISABLED_SevenScenesFiftyFramesDense) {
  DAGE_REQUIRE_SHARED("datasets/7scenes-seq");
  const auto dm = SevenScenesDenseDepth(4, -1);
  EXPECT_LE(dm.abs_rel, 0.08);
  EXPECT_GE(dm.coverage, 0.60);
}

TEST(ClassicalDegenerate, TooFewFrames) {
  const auto& sc = test::CachedScene(320, 240, 10);
  const std::string e = CoreError(test::FramesFromImages({sc.images[0]}));
  EXPECT_NE(e.find("at least 2 frames"), std::string::npos) << e;
}

TEST(ClassicalDegenerate, TexturelessFrames) {
  std::vector<cv::Mat> imgs;
  for (int i = 0; i < 4; ++i) imgs.push_back(cv::Mat(240, 320, CV_8UC3, cv::Scalar(90 + i, 90, 90)));
  const std::string e = CoreError(test::FramesFromImages(imgs));
  EXPECT_NE(e.find("texture"), std::string::npos) << e;
}

TEST(ClassicalDegenerate, IdenticalFrames) {
  const auto& sc = test::CachedScene(320, 240, 10);
  const std::string e = CoreError(test::FramesFromImages({sc.images[2], sc.images[2].clone(), sc.images[2].clone()}));
  EXPECT_NE(e.find("parallax"), std::string::npos) << e;
}

// Views of two unrelated scenes: nothing matches, and the error says so (not "parallax").
TEST(ClassicalDegenerate, NoVerifiedPairIsNamedAsSuch) {
  const auto& a = test::CachedScene(320, 240, 10);
  SyntheticOptions o;
  o.width = 320; o.height = 240; o.focal = 262.5; o.num_frames = 2; o.seed = 99;
  const SyntheticScene b = GenerateSyntheticScene(o);
  const std::string e = CoreError(test::FramesFromImages({a.images[0], b.images[0]}));
  EXPECT_NE(e.find("could be matched"), std::string::npos) << e;
  EXPECT_EQ(e.find("parallax"), std::string::npos) << e;
}

TEST(ClassicalDegenerate, PureRotation) {
  SyntheticOptions o;
  o.width = 320; o.height = 240; o.focal = 262.5; o.num_frames = 5;
  o.trajectory = Trajectory::kRotation;
  const SyntheticScene sc = GenerateSyntheticScene(o);
  const std::string e = CoreError(test::FramesFromImages(sc.images));
  EXPECT_NE(e.find("parallax"), std::string::npos) << e;
}

TEST(ClassicalDegenerate, TwoDisjointScenesKeepOneAndNameTheRest) {
  const auto& a = test::CachedScene(320, 240, 10);
  SyntheticOptions o;
  o.width = 320; o.height = 240; o.focal = 262.5; o.num_frames = 4; o.seed = 99;
  const SyntheticScene b = GenerateSyntheticScene(o);
  std::vector<cv::Mat> imgs(a.images.begin(), a.images.begin() + 6);
  imgs.insert(imgs.end(), b.images.begin(), b.images.end());
  ClassicalOptions opt;
  opt.dense = false;
  ClassicalReport rep;
  const Prediction p = RunClassicalCore(test::FramesFromImages(imgs), opt, nullptr, &rep);
  EXPECT_EQ(rep.registered, 6);
  ASSERT_EQ(rep.unregistered.size(), 4u);
  EXPECT_EQ(rep.unregistered[0], "00006.png");
  for (int i = 6; i < 10; ++i) EXPECT_FALSE(p.frames[i].registered);
}
