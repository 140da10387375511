// The lens models (COLMAP's SIMPLE_RADIAL, RADIAL, OPENCV): distortion and its inverse, images
// and maps resampled through a lens, the COLMAP camera conversion, and bundle adjustment
// recovering known coefficients.
#include <gtest/gtest.h>

#include <random>

#include "export/colmap_model.h"
#include "scene/lens.h"
#include "scene/undistortion.h"
#include "stages/core/classical/bundle_adjustment.h"
#include "stages/core/classical/reprojection_cost.h"

#include <ceres/autodiff_cost_function.h>
#include <Eigen/Geometry>

using namespace dage;

namespace {

Intrinsics Lens(DistortionModel m, std::vector<double> params) {
  Intrinsics in = Intrinsics::FromFocal(640, 480, 500);
  in.cx = 322.5;
  in.cy = 236.0;
  in.distortion = m;
  in.distortion_params = std::move(params);
  return in;
}

// The residual as automatic differentiation evaluates it.
struct ReferenceResidual {
  double u, v;
  template <typename T>
  bool operator()(const T* cam, const T* q, const T* t, const T* X, T* res) const {
    return ReprojectionResidual(cam, q, t, X, u, v, res);
  }
};

}  // namespace

TEST(Lens, UndistortInvertsDistortForEachModel) {
  for (const Intrinsics& in : {Lens(DistortionModel::kSimpleRadial, {-0.2}), Lens(DistortionModel::kRadial, {-0.25, 0.08}),
                               Lens(DistortionModel::kOpenCV, {0.1, -0.03, 0.002, -0.001})}) {
    double worst = 0;
    for (int y = 0; y < in.height; y += 17)
      for (int x = 0; x < in.width; x += 13) {
        const Eigen::Vector3d ray = in.UnprojectWithLens(x, y);
        ASSERT_TRUE(ray.allFinite()) << x << "," << y;
        worst = std::max(worst, (in.ProjectWithLens(ray) - Eigen::Vector2d(x, y)).norm());
      }
    EXPECT_LT(worst, 1e-6) << int(in.distortion);
  }
}

TEST(Lens, DistortionMatchesTheOpenCvFormula) {
  // x' = x (1 + k1 r^2 + k2 r^4) + 2 p1 x y + p2 (r^2 + 2 x^2), and y' alike with p1, p2 swapped.
  const LensCoefficients k{0.1, -0.03, 0.002, -0.001};
  const double x = 0.3, y = -0.2, r2 = x * x + y * y, rad = 1 + k[0] * r2 + k[1] * r2 * r2;
  const Eigen::Vector2d d = DistortNormalized(k, Eigen::Vector2d(x, y));
  EXPECT_NEAR(d.x(), x * rad + 2 * k[2] * x * y + k[3] * (r2 + 2 * x * x), 1e-15);
  EXPECT_NEAR(d.y(), y * rad + k[2] * (r2 + 2 * y * y) + 2 * k[3] * x * y, 1e-15);
}

TEST(Lens, UndistortedImageIsThePinholeImage) {
  // A pattern drawn as the pinhole camera sees it, then as the lens bends it: undistorting the
  // second gives back the first (away from the border the lens pushes out of view).
  const Intrinsics lens = Lens(DistortionModel::kRadial, {-0.2, 0.05});
  const Intrinsics pin = lens.Pinhole();
  auto pattern = [](const Eigen::Vector3d& ray) { return float(0.5 + 0.5 * std::sin(9 * ray.x()) * std::cos(7 * ray.y())); };
  cv::Mat through_lens(lens.height, lens.width, CV_32F), pinhole(lens.height, lens.width, CV_32F);
  for (int y = 0; y < lens.height; ++y)
    for (int x = 0; x < lens.width; ++x) {
      through_lens.at<float>(y, x) = pattern(lens.UnprojectWithLens(x, y));
      pinhole.at<float>(y, x) = pattern(pin.Unproject(x, y));
    }
  const cv::Mat undistorted = UndistortImage(through_lens, lens, cv::INTER_LINEAR);
  double worst = 0;
  for (int y = 80; y < lens.height - 80; ++y)
    for (int x = 80; x < lens.width - 80; ++x) worst = std::max(worst, double(std::abs(undistorted.at<float>(y, x) - pinhole.at<float>(y, x))));
  EXPECT_LT(worst, 0.02);
  EXPECT_GT(MaxLensDisplacementPx(lens), 10.0);
  EXPECT_EQ(MaxLensDisplacementPx(lens.Pinhole()), 0.0);
}

TEST(Lens, MapsMovedThroughTheLensKeepTheirRays) {
  // A plane's pointmap on the pinhole grid, moved onto the lens grid: each pixel's point must
  // lie on that pixel's ray through the lens (to the pinhole grid's rounding).
  const Intrinsics lens = Lens(DistortionModel::kSimpleRadial, {-0.15}).Rescaled(320, 240);
  const Intrinsics pin = lens.Pinhole();
  FramePrediction f;
  f.points = cv::Mat(240, 320, CV_32FC3);
  f.confidence = cv::Mat(240, 320, CV_32F, cv::Scalar(1));
  for (int y = 0; y < 240; ++y)
    for (int x = 0; x < 320; ++x) {
      const Eigen::Vector3d p = pin.Unproject(x, y) * (2.0 + 0.001 * x);
      f.points.at<cv::Vec3f>(y, x) = cv::Vec3f(float(p.x()), float(p.y()), float(p.z()));
    }
  f.intrinsics = pin;
  MapsThroughLens(f, Lens(DistortionModel::kSimpleRadial, {-0.15}));
  EXPECT_EQ(f.intrinsics.width, 320);
  EXPECT_TRUE(f.intrinsics.HasDistortion());
  double worst = 0;
  int valid = 0;
  for (int y = 0; y < 240; ++y)
    for (int x = 0; x < 320; ++x) {
      const cv::Vec3f p = f.points.at<cv::Vec3f>(y, x);
      if (!std::isfinite(p[2])) continue;
      ++valid;
      worst = std::max(worst, (lens.ProjectWithLens(Eigen::Vector3d(p[0], p[1], p[2])) - Eigen::Vector2d(x, y)).norm());
    }
  EXPECT_GT(valid, 320 * 240 * 8 / 10);  // a barrel lens sees past the pinhole frame at its corners
  EXPECT_LT(worst, 1.0);  // nearest pixel of the pinhole grid, mapped through the lens (barrel: < 1 px)
}

TEST(Lens, ColmapCamerasRoundTripAndRefuseWhatTheyCannotHold) {
  const Intrinsics in = Lens(DistortionModel::kOpenCV, {0.1, -0.03, 0.002, -0.001});
  EXPECT_EQ(ColmapModelNameOf(in), "OPENCV");
  ColmapCamera c;
  c.model = "OPENCV";
  c.width = 640;
  c.height = 480;
  c.params = ColmapParamsOf("OPENCV", in);
  const Intrinsics back = IntrinsicsOfColmapCamera(c);
  EXPECT_NEAR(back.cx, in.cx, 1e-12);
  EXPECT_EQ(back.distortion_params, in.distortion_params);
  EXPECT_THROW(ColmapParamsOf("SIMPLE_RADIAL", in), std::exception);  // p1, p2 do not fit
  const Intrinsics radial = Lens(DistortionModel::kSimpleRadial, {-0.2});
  EXPECT_EQ(ColmapModelNameOf(radial), "SIMPLE_RADIAL");
  EXPECT_EQ(ColmapParamsOf("RADIAL", radial).size(), 5u);  // a richer model holds it with zeros
  EXPECT_THROW(ColmapParamsOf("PINHOLE", radial), std::exception);
}

TEST(Lens, BundleAdjustmentRecoversTheCoefficients) {
  // Exact observations of random points by 6 cameras through a RADIAL lens; the adjustment
  // starts from no distortion and must find k1, k2 (and keep the poses).
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  SfmReconstruction r;
  SfmCamera truth;
  truth.f = 500;
  truth.cx = 320;
  truth.cy = 240;
  truth.model = DistortionModel::kRadial;
  truth.lens = {-0.18, 0.04, 0, 0};
  r.cameras = {truth};
  for (int i = 0; i < 6; ++i) {
    SfmImage im;
    im.registered = true;
    const double a = (i - 2.5) * 0.12;
    im.q = Eigen::Quaterniond(Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()));
    im.t = -(im.q * Eigen::Vector3d(4 * std::sin(a), 0.1 * i, 4 - 4 * std::cos(a)));
    r.images.push_back(im);
  }
  r.keypoints.resize(6);
  for (int k = 0; k < 400; ++k) {
    SfmTrack tr;
    tr.X = Eigen::Vector3d(2.5 * u(rng), 1.8 * u(rng), 4 + u(rng));
    for (int i = 0; i < 6; ++i) {
      const Eigen::Vector2d px = truth.Project(r.images[i].q * tr.X + r.images[i].t);
      if (px.x() < 0 || px.y() < 0 || px.x() > 639 || px.y() > 479) continue;
      tr.observations.push_back({i, int(r.keypoints[i].size())});
      r.keypoints[i].push_back(px);
    }
    if (tr.observations.size() < 2) continue;
    tr.triangulated = true;
    tr.X += Eigen::Vector3d(0.01 * u(rng), 0.01 * u(rng), 0.01 * u(rng));
    r.tracks.push_back(tr);
  }
  r.cameras[0].lens = {0, 0, 0, 0};
  r.UpdateUndistorted();
  BundleOptions b;
  b.refine_focal = false;
  b.refine_lens = true;
  b.fixed_image = 0;
  b.max_iterations = 100;
  const BundleReport rep = BundleAdjust(r, b);
  EXPECT_GT(rep.initial_rmse_px, 1.0);
  EXPECT_LT(rep.final_rmse_px, 1e-3);
  EXPECT_NEAR(r.cameras[0].lens[0], -0.18, 1e-4);
  EXPECT_NEAR(r.cameras[0].lens[1], 0.04, 1e-4);
  EXPECT_EQ(r.cameras[0].lens[2], 0.0);  // RADIAL has no tangential terms: held at zero
  // The undistorted keypoints follow the new coefficients.
  const Eigen::Vector2d kp = r.keypoints[1][0];
  EXPECT_LT((r.cameras[0].Project(Eigen::Vector3d(((r.undistorted[1][0] - Eigen::Vector2d(320, 240)) / 500).homogeneous())) - kp).norm(), 1e-6);
}

// The bundle adjustment's hand-written derivatives against Ceres' automatic differentiation of
// the same residual, for every camera mode, with and without a lens, at unnormalised quaternions
// too (QuaternionRotatePoint normalises, so its derivative has a radial part).
TEST(Lens, ReprojectionCostDerivativesMatchAutomaticDifferentiation) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-1, 1);
  double worst = 0, worst_residual = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const bool lens = trial % 2 == 1;
    CameraParams cam = {500 + 100 * U(rng), 320 + 10 * U(rng), 240 + 10 * U(rng), 0, 0, 0, 0};
    if (lens) cam = {cam[0], cam[1], cam[2], 0.2 * U(rng), 0.05 * U(rng), 0.002 * U(rng), 0.002 * U(rng)};
    const double scale = trial % 3 == 0 ? 1.0 + 0.3 * U(rng) : 1.0;
    Eigen::Quaterniond qe(Eigen::AngleAxisd(U(rng), Eigen::Vector3d(U(rng), U(rng), U(rng)).normalized()));
    double q[4] = {scale * qe.w(), scale * qe.x(), scale * qe.y(), scale * qe.z()};
    double t[3] = {0.3 * U(rng), 0.3 * U(rng), 0.3 * U(rng)};
    // A point in front of the camera: X = R^T (p - t) for p at depth 2 to 6.
    const Eigen::Vector3d pc(0.8 * U(rng), 0.6 * U(rng), 4 + 2 * U(rng));
    const Eigen::Vector3d Xw = qe.conjugate() * (pc - Eigen::Vector3d(t[0], t[1], t[2]));
    double X[3] = {Xw.x(), Xw.y(), Xw.z()};
    const double u = 300 + 50 * U(rng), v = 250 + 50 * U(rng);

    ceres::AutoDiffCostFunction<ReferenceResidual, 2, kCameraParams, 4, 3, 3> reference(new ReferenceResidual{u, v});
    double ref_res[2], ref_j[4][2 * kCameraParams];
    double* ref_jac[4] = {ref_j[0], ref_j[1], ref_j[2], ref_j[3]};
    const double* ref_params[4] = {cam.data(), q, t, X};
    ASSERT_TRUE(reference.Evaluate(ref_params, ref_res, ref_jac));

    // The reference's Jacobians as the cost's blocks: camera, pose (q then t), point.
    auto want = [&](int block, int r, int c) {
      if (block == 0) return ref_j[0][r * kCameraParams + c];
      if (block == 1) return c < 4 ? ref_j[1][r * 4 + c] : ref_j[2][r * 3 + c - 4];
      return ref_j[3][r * 3 + c];
    };
    double pose[7] = {q[0], q[1], q[2], q[3], t[0], t[1], t[2]};
    for (auto mode : {ReprojectionCost::Camera::kFree, ReprojectionCost::Camera::kFocalOnly, ReprojectionCost::Camera::kHeld}) {
      ReprojectionCost cost(u, v, mode, cam);
      std::vector<const double*> params;
      std::vector<int> blocks, cols;
      double f = cam[0];
      if (mode == ReprojectionCost::Camera::kFree) params.push_back(cam.data()), blocks.push_back(0), cols.push_back(kCameraParams);
      if (mode == ReprojectionCost::Camera::kFocalOnly) params.push_back(&f), blocks.push_back(0), cols.push_back(1);
      params.insert(params.end(), {pose, X});
      blocks.insert(blocks.end(), {1, 2});
      cols.insert(cols.end(), {7, 3});
      double res[2], j[3][2 * kCameraParams];
      double* jac[3] = {j[0], j[1], j[2]};
      ASSERT_TRUE(cost.Evaluate(params.data(), res, jac));
      // The same expressions (dual numbers divide through a reciprocal: last-bit differences).
      worst_residual = std::max({worst_residual, std::abs(res[0] - ref_res[0]), std::abs(res[1] - ref_res[1])});
      for (size_t k = 0; k < blocks.size(); ++k)
        for (int r = 0; r < 2; ++r)
          for (int c = 0; c < cols[k]; ++c) {
            const double w = want(blocks[k], r, c), got = j[k][r * cols[k] + c];
            worst = std::max(worst, std::abs(got - w) / (1.0 + std::abs(w)));
          }
    }
  }
  EXPECT_LT(worst, 1e-9) << "largest relative difference of a derivative";
  EXPECT_LT(worst_residual, 1e-10) << "largest difference of a residual [px]";
}
