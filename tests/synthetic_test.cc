// The synthetic scene generator: exact, deterministic ground truth.
#include <gtest/gtest.h>

#include <cmath>

#include "datasets/loaders.h"
#include "datasets/synthetic_scene.h"
#include "tests/test_util.h"

using namespace dage;

namespace {
// Inverse depth is affine in pixel coordinates on a plane, so interpolate 1/z.
bool InvDepthBilinear(const cv::Mat& d, double u, double v, double* z) {
  const int x0 = int(std::floor(u)), y0 = int(std::floor(v));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= d.cols || y0 + 1 >= d.rows) return false;
  const float a = d.at<float>(y0, x0), b = d.at<float>(y0, x0 + 1), c = d.at<float>(y0 + 1, x0), e = d.at<float>(y0 + 1, x0 + 1);
  if (!(a > 0 && b > 0 && c > 0 && e > 0)) return false;
  const float lo = std::min({a, b, c, e}), hi = std::max({a, b, c, e});
  if (hi - lo > 0.02f * lo) return false;  // a depth edge: not one surface
  const double fx = u - x0, fy = v - y0;
  const double inv = (1 / a * (1 - fx) + 1 / b * fx) * (1 - fy) + (1 / c * (1 - fx) + 1 / e * fx) * fy;
  *z = 1 / inv;
  return true;
}
}  // namespace

TEST(Synthetic, GroundTruthDepthReprojectsBelowHalfPixel) {
  const auto& sc = test::CachedScene(320, 240, 6);
  for (auto [i, j] : {std::pair<int, int>{0, 1}, {2, 4}, {5, 3}}) {
    const Pose& Pi = sc.poses[i];
    const Pose& Pj = sc.poses[j];
    int tested = 0, good = 0;
    double worst = 0;
    for (int v = 0; v < sc.intrinsics.height; v += 3)
      for (int u = 0; u < sc.intrinsics.width; u += 3) {
        const float z = sc.depth[i].at<float>(v, u);
        if (!(z > 0)) continue;
        const Eigen::Vector3d X = Pi.CameraToWorld(sc.intrinsics.Unproject(u, v) * z);
        const Eigen::Vector3d xj = Pj.WorldToCamera(X);
        if (xj.z() <= 0) continue;
        const Eigen::Vector2d pj = sc.intrinsics.Project(xj);
        double zj;
        if (!InvDepthBilinear(sc.depth[j], pj.x(), pj.y(), &zj)) continue;
        if (std::abs(zj - xj.z()) > 0.01 * xj.z()) continue;  // occluded in j
        const Eigen::Vector3d Xb = Pj.CameraToWorld(sc.intrinsics.Unproject(pj.x(), pj.y()) * zj);
        const Eigen::Vector2d back = sc.intrinsics.Project(Pi.WorldToCamera(Xb));
        const double err = (back - Eigen::Vector2d(u, v)).norm();
        ++tested;
        good += err < 0.5;
        worst = std::max(worst, err);
      }
    ASSERT_GT(tested, 1000) << "frames " << i << "," << j << " share too little";
    // Interpolating depth between pixels is exact on planes only; curved patches and pixels
    // straddling two faces make up the rest.
    EXPECT_GE(double(good) / tested, 0.995) << "frames " << i << "," << j << " worst " << worst;
    EXPECT_LT(worst, 2.0);
  }
}

TEST(Synthetic, DeterministicForASeed) {
  SyntheticOptions o;
  o.width = 96; o.height = 72; o.focal = 80; o.num_frames = 2;
  const auto a = GenerateSyntheticScene(o), b = GenerateSyntheticScene(o);
  EXPECT_EQ(cv::norm(a.images[1], b.images[1], cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a.depth[1], b.depth[1], cv::NORM_INF), 0.0);
  o.seed = 8;
  const auto c = GenerateSyntheticScene(o);
  EXPECT_GT(cv::norm(a.images[0], c.images[0], cv::NORM_L1), 0.0);
}

TEST(Synthetic, SurfaceSamplesLieOnTheMeshAndAreVisible) {
  const auto& sc = test::CachedScene(320, 240, 6);
  ASSERT_GT(sc.surface.size(), 10000u);
  // Every sample is on some primitive: a ray from just outside along -normal hits it at ~0.
  int on = 0;
  for (size_t k = 0; k < sc.surface.size(); k += 97) {
    const Eigen::Vector3d p = sc.surface.points[k].cast<double>(), n = sc.surface.normals[k].cast<double>();
    const double t = CastRay(sc.primitives, p + 1e-3 * n, -n, nullptr, nullptr);
    on += std::abs(t - 1e-3) < 2e-3;
  }
  EXPECT_GE(on, int(0.99 * (sc.surface.size() / 97)));
}

TEST(Synthetic, WrittenSceneLoadsBack) {
  const std::string dir = test::CachedSceneDir(320, 240, 6);
  const GroundTruth gt = LoadGroundTruth(dir);
  const auto& sc = test::CachedScene(320, 240, 6);
  ASSERT_EQ(gt.size(), 6u);
  EXPECT_LT((gt.poses[3].Matrix() - sc.poses[3].Matrix()).norm(), 1e-9);
  EXPECT_EQ(cv::norm(gt.depth[2], sc.depth[2], cv::NORM_INF), 0.0);
  EXPECT_EQ(gt.surface.size(), sc.surface.size());
  EXPECT_NEAR(gt.intrinsics[0].fx, sc.intrinsics.fx, 1e-12);
}
