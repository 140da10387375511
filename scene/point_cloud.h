// Plain point cloud and triangle mesh containers shared by fuse, mesh, export and eval.
#pragma once
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

namespace dage {

struct PointCloud {
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Vector3f> normals;            // empty or same size as points
  std::vector<std::array<uint8_t, 3>> colors;      // empty or same size
  std::vector<float> confidence;                   // empty or same size
  size_t size() const { return points.size(); }
  bool HasNormals() const { return !normals.empty() && normals.size() == points.size(); }
  bool HasColors() const { return !colors.empty() && colors.size() == points.size(); }
};

struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<std::array<uint8_t, 3>> colors;      // per vertex, optional
  std::vector<Eigen::Vector3f> normals;            // per vertex, optional
  std::vector<std::array<int, 3>> faces;
};

}  // namespace dage
