// Refine, fuse and mesh on synthetic predictions (ground truth plus controlled noise).
#include <gtest/gtest.h>

#include <cmath>

#include "fusion/cloud_ops.h"
#include "stages/eval/metrics.h"
#include "stages/fuse/fuse.h"
#include "stages/mesh/mesh.h"
#include "stages/refine/refine.h"
#include "tests/test_util.h"

using namespace dage;

namespace {
TrajectoryMetrics Errors(const Prediction& p, const SyntheticScene& sc) {
  std::vector<Pose> est;
  for (const auto& f : p.frames) est.push_back(f.pose);
  return EvaluateTrajectory(est, sc.poses, false);
}
}  // namespace

TEST(Fuse, NoiseFreePredictionsMatchTheSurface) {
  const auto& sc = test::CachedScene(640, 480, 10);
  Prediction p = test::PredictionFromScene(sc);
  FuseOptions opt;
  // The GT surface holds what any one camera sees; noise-free maps need no multi-view vote.
  opt.min_consistent_views = 0;
  FuseReport rep;
  const PointCloud cloud = FusePrediction(test::FramesOf(sc), p, opt, &rep);
  ASSERT_GT(cloud.size(), 10000u);
  ASSERT_TRUE(cloud.HasNormals());
  const double ext = sc.Extent();
  const auto m = EvaluateClouds(cloud, sc.surface, 0.005 * ext);
  RecordProperty("accuracy_rel", std::to_string(m.accuracy_mean / ext));
  RecordProperty("completeness_rel", std::to_string(m.completeness_mean / ext));
  EXPECT_LT(m.accuracy_mean, 0.002 * ext) << m.accuracy_mean;
  EXPECT_LT(m.completeness_mean, 0.002 * ext) << m.completeness_mean << " median " << m.completeness_median;
  EXPECT_GT(m.normal_consistency, 0.95);
}

TEST(Fuse, PoseNoiseWithIcp) {
  const auto& sc = test::CachedScene(320, 240, 10);
  const double ext = sc.Extent();
  Prediction p = test::PredictionFromScene(sc, 0.3, 0.003 * ext, 0.0, 5);
  FuseOptions opt;
  opt.icp = true;
  opt.min_consistent_views = 0;  // misregistered frames disagree before ICP has run
  FuseReport rep;
  const PointCloud cloud = FusePrediction(test::FramesOf(sc), p, opt, &rep);
  const auto m = EvaluateClouds(cloud, sc.surface, 0.005 * ext);
  EXPECT_LT(m.accuracy_mean, 0.01 * ext) << m.accuracy_mean;
  EXPECT_LT(m.completeness_mean, 0.01 * ext) << m.completeness_mean;
}

TEST(Mesh, PoissonOfTheFusedCloud) {
  const auto& sc = test::CachedScene(320, 240, 10);
  Prediction p = test::PredictionFromScene(sc);
  FuseOptions fo;
  const PointCloud cloud = FusePrediction(test::FramesOf(sc), p, fo, nullptr);
  MeshOptions mo;
  MeshReport rep;
  const TriangleMesh mesh = ReconstructSurface(cloud, mo, &rep);
  ASSERT_GT(mesh.faces.size(), 1000u);
  const double ext = sc.Extent();
  // Mean distance of mesh samples (vertices and face centroids) to the GT surface.
  PointCloud samples;
  for (const auto& f : mesh.faces) samples.points.push_back((mesh.vertices[f[0]] + mesh.vertices[f[1]] + mesh.vertices[f[2]]) / 3.f);
  const auto m = EvaluateClouds(samples, sc.surface, 0.005 * ext);
  EXPECT_LT(m.accuracy_mean, 0.005 * ext) << m.accuracy_mean;
  // No face farther than 2 % of the extent from the input cloud.
  NearestNeighbours nn(cloud.points);
  float worst = 0;
  for (const auto& c : samples.points) {
    float d;
    nn.Nearest(c, &d);
    worst = std::max(worst, d);
  }
  EXPECT_LT(worst, 0.02 * ext);
}

TEST(Mesh, GridMeshDoesNotBridgeDepthEdges) {
  const auto& sc = test::CachedScene(320, 240, 10);
  Prediction p = test::PredictionFromScene(sc);
  p.frames.resize(1);
  const TriangleMesh m = GridMesh(p, 0.03);
  ASSERT_GT(m.faces.size(), 100000u);
  float longest = 0;
  for (const auto& f : m.faces) longest = std::max(longest, (m.vertices[f[0]] - m.vertices[f[1]]).norm());
  EXPECT_LT(longest, 0.3f);
}

TEST(Refine, ReducesPoseNoiseFivefold) {
  const auto& sc = test::CachedScene(640, 480, 10);
  const double ext = sc.Extent();
  Prediction p = test::PredictionFromScene(sc, 1.0, 0.02 * ext, 0.002, 11);
  const auto before = Errors(p, sc);
  RefineOptions opt;
  const RefineReport rep = RefinePrediction(test::FramesOf(sc), p, opt);
  const auto after = Errors(p, sc);
  EXPECT_LT(rep.rmse_after_px, rep.rmse_before_px);
  EXPECT_LT(after.ate_rmse * 5, before.ate_rmse) << before.ate_rmse << " -> " << after.ate_rmse;
  EXPECT_LT(after.rotation_error_mean_deg * 5, before.rotation_error_mean_deg)
      << before.rotation_error_mean_deg << " -> " << after.rotation_error_mean_deg;
}

TEST(Refine, NoiseFreePredictionsBarelyMove) {
  const auto& sc = test::CachedScene(640, 480, 10);
  Prediction p = test::PredictionFromScene(sc);
  RefineOptions opt;
  RefinePrediction(test::FramesOf(sc), p, opt);
  double worst = 0;
  for (size_t i = 0; i < p.frames.size(); ++i) worst = std::max(worst, (p.frames[i].pose.t - sc.poses[i].t).norm());
  std::vector<Pose> est;
  for (const auto& f : p.frames) est.push_back(f.pose);
  // Measured 2.2 mm (2e-4 of the extent) at 640x480: SIFT localisation bias, see the closing note.
  EXPECT_LT(worst, 5e-4 * sc.Extent()) << worst << " sim3-aligned ATE " << EvaluateTrajectory(est, sc.poses, true).ate_rmse;
}
