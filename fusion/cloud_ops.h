// Point-cloud operations backed by PCL (kd-tree search, voxel grid, statistical outlier
// removal, normal estimation, point-to-plane ICP). The only files that include PCL headers are
// cloud_ops.cc, so the rest of the project compiles without them.
#pragma once
#include <Eigen/Core>
#include <vector>

#include "fusion/alignment.h"
#include "scene/point_cloud.h"

namespace dage {

// Nearest-neighbour index over a fixed set of points.
class NearestNeighbours {
 public:
  explicit NearestNeighbours(const std::vector<Eigen::Vector3f>& points);
  ~NearestNeighbours();
  // Index of and distance to the nearest point (-1 if the set is empty).
  int Nearest(const Eigen::Vector3f& q, float* dist) const;
  // Indices of the k nearest points.
  std::vector<int> KNearest(const Eigen::Vector3f& q, int k) const;
  // Number of points within radius (up to max_count).
  int CountWithin(const Eigen::Vector3f& q, float radius, int max_count) const;
  // Indices of all points within radius.
  std::vector<int> Within(const Eigen::Vector3f& q, float radius) const;

 private:
  struct Impl;
  Impl* impl_;
};

// Voxel-grid downsampling (centroid of each voxel; colours, normals and confidence averaged).
PointCloud VoxelDownsample(const PointCloud& in, double voxel);
// Statistical outlier removal: drop points whose mean k-NN distance exceeds mean + std_mul * std.
PointCloud RemoveStatisticalOutliers(const PointCloud& in, int k, double std_mul);
// Estimates normals from k neighbours (PCA) and orients each towards viewpoints[i] when given.
void EstimateNormals(PointCloud& cloud, int k, const std::vector<Eigen::Vector3f>* viewpoints);
// Point-to-plane ICP of src onto dst (dst needs normals). Returns the rigid correction and sets
// *converged; max_corr is the correspondence distance.
Sim3 IcpPointToPlane(const PointCloud& src, const PointCloud& dst, double max_corr, int max_iterations, bool* converged);
// Point-to-point ICP (optionally with scale) of src onto dst.
Sim3 IcpPointToPoint(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst, double max_corr, int max_iterations,
                     bool with_scale);
// Mean spacing: mean distance of each (sampled) point to its nearest neighbour.
double MeanSpacing(const std::vector<Eigen::Vector3f>& pts, int samples = 2000);
// Diagonal of the axis-aligned bounding box.
double BoundingDiagonal(const std::vector<Eigen::Vector3f>& pts);

}  // namespace dage
