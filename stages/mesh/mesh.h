// Mesh: CGAL surface reconstruction of the fused cloud (screened Poisson by default,
// advancing-front and scale-space as alternatives) with cleanup, or per-frame grid meshes.
#pragma once
#include "scene/point_cloud.h"
#include "scene/prediction.h"
#include "stages/mesh/mesh_options.h"

namespace dage {

struct MeshReport {
  size_t vertices = 0, faces = 0, faces_removed_far = 0, faces_removed_long = 0, components_removed = 0;
  double spacing = 0;
};

TriangleMesh ReconstructSurface(const PointCloud& cloud, const MeshOptions& opt, MeshReport* report);
// Quads between valid neighbouring pixels of every pointmap, in world coordinates.
TriangleMesh GridMesh(const Prediction& pred, double max_rel_depth_jump);

}  // namespace dage
