// The sparse model checks, one case per rejection reason, on a small exact model: 4 cameras on
// a ring looking at a cloud of points, every point seen by every camera with its exact projection.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "stages/core/classical/model_checks.h"

using namespace dage;

namespace {

SfmReconstruction ExactModel() {
  SfmReconstruction r;
  r.cameras.push_back({500, 320, 240});
  const int n = 4;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::vector<Eigen::Vector3d> pts;
  for (int k = 0; k < 200; ++k) pts.emplace_back(u(rng), u(rng), u(rng));
  r.keypoints.resize(n);
  for (int i = 0; i < n; ++i) {
    SfmImage im;
    im.registered = true;
    // Camera on a circle of radius 4 around the origin, looking at it.
    const double a = 0.4 * i;
    const Eigen::Vector3d c(4 * std::sin(a), 0, -4 * std::cos(a));
    const Eigen::Vector3d z = -c.normalized(), x = Eigen::Vector3d::UnitY().cross(z).normalized(), y = z.cross(x);
    Eigen::Matrix3d Rwc;  // world-to-camera
    Rwc.row(0) = x.transpose();
    Rwc.row(1) = y.transpose();
    Rwc.row(2) = z.transpose();
    im.q = Eigen::Quaterniond(Rwc);
    im.t = -Rwc * c;
    r.images.push_back(im);
  }
  for (size_t k = 0; k < pts.size(); ++k) {
    SfmTrack tr;
    tr.triangulated = true;
    tr.X = pts[k];
    for (int i = 0; i < n; ++i) {
      double z;
      r.keypoints[i].push_back(ProjectPoint(r, i, pts[k], &z));
      tr.observations.push_back({i, int(k)});
    }
    tr.elements = tr.observations;
    r.tracks.push_back(tr);
  }
  return r;
}

const std::vector<std::string> kNames = {"a.png", "b.png", "c.png", "d.png"};

}  // namespace

TEST(ModelChecks, AnExactModelPasses) {
  const ModelCheck c = CheckModel(ExactModel(), MapperOptions{}, kNames);
  EXPECT_TRUE(c.ok) << c.reason;
}

TEST(ModelChecks, AFlippedCameraFailsCheirality) {
  SfmReconstruction r = ExactModel();
  // Rotate camera 2 by 180 degrees about its y axis: its points are now behind it.
  r.images[2].q = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY())) * r.images[2].q;
  r.images[2].t = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY()) * r.images[2].t;
  const ModelCheck c = CheckModel(r, MapperOptions{}, kNames);
  EXPECT_FALSE(c.ok);
  EXPECT_NE(c.reason.find("c.png"), std::string::npos) << c.reason;
  EXPECT_NE(c.reason.find("behind"), std::string::npos) << c.reason;
}

TEST(ModelChecks, WrongIntrinsicsFailTheReprojectionError) {
  SfmReconstruction r = ExactModel();
  r.cameras[0].f *= 1.2;  // a focal 20 % off, as a wrong --intrinsics would give
  const ModelCheck c = CheckModel(r, MapperOptions{}, kNames);
  EXPECT_FALSE(c.ok);
  EXPECT_NE(c.reason.find("reprojection RMSE"), std::string::npos) << c.reason;
}

TEST(ModelChecks, TooFewRegisteredFramesFail) {
  SfmReconstruction r = ExactModel();
  std::vector<std::string> names = kNames;
  for (int k = 0; k < 2; ++k) {  // 4 of 6 registered is fine; 2 of 6 is not
    SfmImage im;
    r.images.push_back(im);
    r.keypoints.emplace_back();
    names.push_back("extra" + std::to_string(k) + ".png");
  }
  EXPECT_TRUE(CheckModel(r, MapperOptions{}, names).ok);
  r.images[2].registered = r.images[3].registered = false;
  for (auto& tr : r.tracks) tr.observations.resize(2);
  const ModelCheck c = CheckModel(r, MapperOptions{}, names);
  EXPECT_FALSE(c.ok);
  EXPECT_NE(c.reason.find("only 2 of 6 frames registered"), std::string::npos) << c.reason;
}

TEST(ModelChecks, ARegisteredFrameWithoutPointsFails) {
  SfmReconstruction r = ExactModel();
  for (auto& tr : r.tracks) tr.observations.pop_back();  // nobody is observed by d.png
  const ModelCheck c = CheckModel(r, MapperOptions{}, kNames);
  EXPECT_FALSE(c.ok);
  EXPECT_NE(c.reason.find("d.png observes no 3D point"), std::string::npos) << c.reason;
}
