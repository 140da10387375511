// The state of an incremental reconstruction: cameras, images (poses), tracks and 3D points.
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "scene/sparse_model.h"

namespace dage {

struct SfmCamera {
  double f = 0, cx = 0, cy = 0;   // pixels; one focal (square pixels)
  Eigen::Matrix3d K() const {
    Eigen::Matrix3d k;
    k << f, 0, cx, 0, f, cy, 0, 0, 1;
    return k;
  }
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
  std::vector<std::vector<Eigen::Vector2d>> keypoints;  // per image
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
