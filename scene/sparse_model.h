// Sparse multi-view tracks: per-frame keypoints and 3D points observed by several frames.
#pragma once
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

namespace dage {

struct TrackElement {
  int frame = -1;     // index into Prediction::frames
  int keypoint = -1;  // index into SparseModel::keypoints[frame]
};

struct SparsePoint {
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();  // world coordinates
  std::array<uint8_t, 3> rgb{{128, 128, 128}};
  double error = 0.0;                             // mean reprojection error in pixels
  std::vector<TrackElement> track;
};

struct SparseModel {
  // keypoints[f][k]: pixel position (OpenCV convention) in frame f at its original resolution.
  std::vector<std::vector<Eigen::Vector2d>> keypoints;
  std::vector<SparsePoint> points;
  bool Empty() const { return points.empty(); }
};

}  // namespace dage
