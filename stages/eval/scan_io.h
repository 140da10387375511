// Reading what a scan comparison needs: the scan itself (PLY or STL, point cloud or mesh; a mesh
// is sampled uniformly by area), a 4x4 transform file and a Tanks-and-Temples crop volume.
#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

#include "fusion/alignment.h"
#include "scene/point_cloud.h"

namespace dage {

// A PLY or STL file as points. Faces, when present, are sampled uniformly by area with
// mesh_samples points (a fixed seed, so the same file gives the same samples); otherwise the
// vertices are the points. Fails naming the file when it is unreadable or empty.
PointCloud LoadScanPoints(const std::string& path, int mesh_samples);

// Triangles of a binary or ASCII STL file.
TriangleMesh ReadStl(const std::string& path);

// Area-uniform samples of a triangle mesh (normals from the faces).
PointCloud SampleMesh(const TriangleMesh& mesh, int samples, unsigned seed);

// A 4x4 similarity in a text file (16 numbers, row-major; a trailing "0 0 0 1" row may be left
// out). Scale is read from the upper-left block's determinant.
Sim3 ReadTransformFile(const std::string& path);

// Open3D's SelectionPolygonVolume, as Tanks and Temples ships it (crop.json): a polygon in the
// plane orthogonal to one axis, and a range along that axis.
struct CropVolume {
  int axis = 1;  // 0 x, 1 y, 2 z
  double axis_min = 0, axis_max = 0;
  std::vector<Eigen::Vector2d> polygon;  // the two other coordinates, in axis order
  bool Contains(const Eigen::Vector3f& p) const;
};
CropVolume ReadCropVolume(const std::string& path);
PointCloud Crop(const PointCloud& in, const CropVolume& volume);

}  // namespace dage
