// Refine, fuse and mesh on synthetic predictions (ground truth plus controlled noise).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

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

// Area-uniform samples of a mesh's faces (deterministic), so big flat triangles weigh what they cover.
PointCloud SampleSurface(const TriangleMesh& m, size_t n) {
  std::vector<double> cum;
  double total = 0;
  for (const auto& f : m.faces) {
    total += 0.5 * (m.vertices[f[1]] - m.vertices[f[0]]).cross(m.vertices[f[2]] - m.vertices[f[0]]).norm();
    cum.push_back(total);
  }
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(0, 1);
  PointCloud out;
  for (size_t k = 0; k < n && total > 0; ++k) {
    const size_t f = std::min(cum.size() - 1, size_t(std::lower_bound(cum.begin(), cum.end(), U(rng) * total) - cum.begin()));
    double a = U(rng), b = U(rng);
    if (a + b > 1) { a = 1 - a; b = 1 - b; }
    const auto& t = m.faces[f];
    out.points.push_back(m.vertices[t[0]] + float(a) * (m.vertices[t[1]] - m.vertices[t[0]]) + float(b) * (m.vertices[t[2]] - m.vertices[t[0]]));
  }
  return out;
}

class MeshMethods : public ::testing::TestWithParam<std::string> {};

// Each CGAL method on the fused cloud of noise-free synthetic predictions: mean distance of the
// mesh to the ground-truth surface below 0.5 % of the extent, of the surface to the mesh below
// 1 % (no holes punched by cleanup), and after cleanup no face farther than 2 % from the cloud.
TEST_P(MeshMethods, SurfaceOfTheFusedSyntheticCloud) {
  const auto& sc = test::CachedScene(320, 240, 10);
  Prediction p = test::PredictionFromScene(sc);
  FuseOptions fo;
  const PointCloud cloud = FusePrediction(test::FramesOf(sc), p, fo, nullptr);
  MeshOptions mo;
  mo.method = GetParam();
  MeshReport rep;
  const TriangleMesh mesh = ReconstructSurface(cloud, mo, &rep);
  ASSERT_GT(mesh.faces.size(), 1000u);
  const double ext = sc.Extent();
  const PointCloud samples = SampleSurface(mesh, 200000);
  const auto m = EvaluateClouds(samples, sc.surface, 0.005 * ext);
  RecordProperty("accuracy_rel", std::to_string(m.accuracy_mean / ext));
  RecordProperty("completeness_rel", std::to_string(m.completeness_mean / ext));
  EXPECT_LT(m.accuracy_mean, 0.005 * ext) << mo.method << " accuracy " << m.accuracy_mean;
  EXPECT_LT(m.completeness_mean, 0.01 * ext) << mo.method << " completeness " << m.completeness_mean;
  NearestNeighbours nn(cloud.points);
  float worst = 0;
  for (const auto& f : mesh.faces) {
    float d;
    nn.Nearest((mesh.vertices[f[0]] + mesh.vertices[f[1]] + mesh.vertices[f[2]]) / 3.f, &d);
    worst = std::max(worst, d);
  }
  EXPECT_LT(worst, 0.02 * ext) << mo.method;
  std::printf("[ mesh ] %s: %zu faces, accuracy %.5f, completeness %.5f of the extent, worst face %.5f\n", mo.method.c_str(), mesh.faces.size(),
              m.accuracy_mean / ext, m.completeness_mean / ext, worst / ext);
}

INSTANTIATE_TEST_SUITE_P(Cgal, MeshMethods, ::testing::Values("poisson", "advancing-front", "scale-space"),
                         [](const auto& info) { std::string s = info.param; s.erase(std::remove(s.begin(), s.end(), '-'), s.end()); return s; });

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
  // The bound: 1e-4 of the extent. Measured 0.84 mm = 8.1e-5 at 640x480 (2.2 mm before
  // OpenCV's +0.25 px SIFT keypoint offset was removed); what is left is keypoint noise.
  EXPECT_LT(worst, 1e-4 * sc.Extent()) << worst << " sim3-aligned ATE " << EvaluateTrajectory(est, sc.poses, true).ate_rmse;
}

// The same cloud gives the same mesh whatever the process allocated and freed before (a resumed
// run meshes in a fresh process, an uninterrupted one after the other stages' threads).
TEST(Mesh, PoissonDoesNotDependOnHeapHistory) {
  const auto& sc = test::CachedScene(320, 240, 6);
  Prediction p = test::PredictionFromScene(sc);
  FuseOptions fo;
  // A sparse, noisy cloud (as from half-resolution stereo), where the mesher has many choices.
  PointCloud cloud = VoxelDownsample(FusePrediction(test::FramesOf(sc), p, fo, nullptr), 0.01 * sc.Extent());
  std::mt19937 noise_rng(3);
  std::normal_distribution<float> noise(0.f, float(0.002 * sc.Extent()));
  for (auto& q : cloud.points) q += Eigen::Vector3f(noise(noise_rng), noise(noise_rng), noise(noise_rng));
  cloud.normals.clear();
  EstimateNormals(cloud, 20, nullptr);
  // (Poisson only: CGAL's advancing-front mesher, also behind scale-space, orders its front by
  // (radius, edge address), which no vertex or cell type can change.)
  const std::string method = "poisson";
  MeshOptions mo;
  const TriangleMesh first = ReconstructSurface(cloud, mo, nullptr);
  std::mt19937 rng(7);
  for (int trial = 0; trial < 6; ++trial) {
    // Leave the heap laid out differently: blocks from 16 B to 1 MB, a random half freed.
    std::vector<std::vector<char>> junk;
    for (int i = 0; i < 3000; ++i) junk.emplace_back(16 + rng() % (1u << (4 + rng() % 17)));
    for (auto& j : junk)
      if (rng() % 2) std::vector<char>().swap(j);
    const TriangleMesh again = ReconstructSurface(cloud, mo, nullptr);
    ASSERT_EQ(again.faces.size(), first.faces.size()) << method << " trial " << trial;
    EXPECT_TRUE(again.faces == first.faces && again.vertices == first.vertices) << method << " trial " << trial;
  }
}
