// The state of an incremental reconstruction: cameras, images (poses), tracks and 3D points.
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "scene/camera.h"
#include "scene/lens.h"
#include "scene/sparse_model.h"

namespace dage {

struct SfmCamera {
  double f = 0, cx = 0, cy = 0;   // pixels; one focal (square pixels)
  DistortionModel model = DistortionModel::kNone;  // which of the lens coefficients are free
  LensCoefficients lens{0, 0, 0, 0};                // k1, k2, p1, p2 (zero where the model has none)
  Eigen::Matrix3d K() const {
    Eigen::Matrix3d k;
    k << f, 0, cx, 0, f, cy, 0, 0, 1;
    return k;
  }
  bool HasLens() const { return lens[0] != 0 || lens[1] != 0 || lens[2] != 0 || lens[3] != 0; }
  // Pixel of camera point xc through the lens.
  Eigen::Vector2d Project(const Eigen::Vector3d& xc) const {
    if (!HasLens()) return {f * xc.x() / xc.z() + cx, f * xc.y() / xc.z() + cy};
    const Eigen::Vector2d d = DistortNormalized(lens, Eigen::Vector2d(xc.x() / xc.z(), xc.y() / xc.z()));
    return {f * d.x() + cx, f * d.y() + cy};
  }
  // Where the pixel would be in the ideal pinhole camera (f, cx, cy) without the lens; the
  // pixel itself when the lens cannot be inverted there.
  Eigen::Vector2d Undistort(const Eigen::Vector2d& px) const {
    if (!HasLens()) return px;
    Eigen::Vector2d x;
    if (!UndistortNormalized(lens, Eigen::Vector2d((px.x() - cx) / f, (px.y() - cy) / f), &x)) return px;
    return {f * x.x() + cx, f * x.y() + cy};
  }
  // As dage's Intrinsics (the lens kept) at w x h, and back (one focal: the mean of fx, fy).
  Intrinsics ToIntrinsics(int w, int h) const;
  static SfmCamera FromIntrinsics(const Intrinsics& in);
};

struct SfmImage {
  int camera = 0;
  bool registered = false;
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();  // world-to-camera rotation
  Eigen::Vector3d t = Eigen::Vector3d::Zero();            // world-to-camera translation
  std::vector<int> kp_track;     // keypoint -> track id, or -1
  Eigen::Vector3d Centre() const { return -(q.conjugate() * t); }
};

struct SfmTrack {
  std::vector<TrackElement> elements;   // every (image, keypoint) the matches chained together
  bool triangulated = false;
  Eigen::Vector3d X = Eigen::Vector3d::Zero();
  std::vector<TrackElement> observations;  // the elements currently used by the 3D point
};

struct SfmReconstruction {
  std::vector<SfmCamera> cameras;
  std::vector<SfmImage> images;
  std::vector<SfmTrack> tracks;
  std::vector<std::vector<Eigen::Vector2d>> keypoints;  // per image, as measured (through the lens)
  // The keypoints in each image's ideal pinhole camera (lens removed): what the linear geometry
  // (DLT, PnP, two-view) works on. Equal to keypoints without a lens; UpdateUndistorted()
  // refreshes them whenever the lens coefficients change.
  std::vector<std::vector<Eigen::Vector2d>> undistorted;
  void UpdateUndistorted();
  int NumRegistered() const {
    int n = 0;
    for (const auto& im : images) n += im.registered;
    return n;
  }
  const SfmCamera& CameraOf(int image) const { return cameras[images[image].camera]; }
};

// Reprojection of X into image i: pixel position, and depth in *z (camera z).
Eigen::Vector2d ProjectPoint(const SfmReconstruction& r, int image, const Eigen::Vector3d& X, double* z);
// Linear (DLT) triangulation from several views in pixel coordinates.
bool TriangulateDlt(const SfmReconstruction& r, const std::vector<TrackElement>& obs, Eigen::Vector3d* X);
// Largest angle (degrees) between viewing rays of X from the observing cameras.
double MaxTriangulationAngleDeg(const SfmReconstruction& r, const std::vector<TrackElement>& obs, const Eigen::Vector3d& X);

}  // namespace dage
