// The DTU MVS benchmark's observability mask (ObsMask<scan>_10.mat: a voxel grid ObsMask over
// the bounding box BB at resolution Res) and ground plane (Plane<scan>.mat: P, 4 numbers),
// read from MATLAB files with matio. Only dtu_mask.cc includes matio.
#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

namespace dage {

struct DtuObservationMask {
  Eigen::Vector3d bb_min = Eigen::Vector3d::Zero();
  double resolution = 1;               // voxel edge, scene units (mm)
  int dims[3] = {0, 0, 0};
  std::vector<uint8_t> observed;        // column-major, as MATLAB stores it
  // True when p falls in an observed voxel (voxel index = round((p - BB_min) / Res), as the
  // benchmark's evaluation does).
  bool Observed(const Eigen::Vector3f& p) const;
};

DtuObservationMask ReadDtuObservationMask(const std::string& path);
// The plane P (a x + b y + c z + d); scan points with P . (x, y, z, 1) > 0 count for completeness.
Eigen::Vector4d ReadDtuPlane(const std::string& path);

// Writes a mask file in the benchmark's layout (for tests and for converting own masks).
void WriteDtuObservationMask(const std::string& path, const DtuObservationMask& mask);
void WriteDtuPlane(const std::string& path, const Eigen::Vector4d& plane);

}  // namespace dage
