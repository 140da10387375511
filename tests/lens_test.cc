// The lens models (COLMAP's SIMPLE_RADIAL, RADIAL, OPENCV): distortion and its inverse, images
// and maps resampled through a lens, the COLMAP camera conversion, and bundle adjustment
// recovering known coefficients.
#include <gtest/gtest.h>

#include <random>

#include "export/colmap_model.h"
#include "scene/lens.h"
#include "scene/undistortion.h"
#include "stages/core/classical/bundle_adjustment.h"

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
