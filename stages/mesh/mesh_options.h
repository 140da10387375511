// Options of the mesh stage (CGAL surface reconstruction).
#pragma once
#include <string>

#include "base/options_model.h"

namespace dage {

struct MeshOptions {
  std::string method = "poisson";
  double poisson_spacing_factor = 1.0;
  double poisson_sm_angle = 20.0;
  double poisson_sm_radius = 30.0;
  double poisson_sm_distance = 0.375;
  int poisson_max_points = 40000;
  double max_distance_factor = 3.0;
  double max_edge_factor = 8.0;
  int keep_components = 1;
  bool obj = false;
  double grid_max_rel_depth_jump = 0.03;
  template <class V> void Visit(V&& v) {
    DAGE_OPTION(method, "poisson|advancing-front|scale-space|grid|none", "Surface reconstruction method (none: no mesh)");
    DAGE_OPTION(poisson_spacing_factor, "spacings", "Poisson: multiple of the average point spacing");
    DAGE_OPTION(poisson_sm_angle, "deg", "Poisson mesher: minimum triangle angle");
    DAGE_OPTION(poisson_sm_radius, "spacings", "Poisson mesher: largest triangle size");
    DAGE_OPTION(poisson_sm_distance, "spacings", "Poisson mesher: surface approximation error");
    DAGE_OPTION(poisson_max_points, "count", "Poisson: a denser cloud is thinned on a voxel grid to this many points first (the mesh keeps the full cloud's spacing; 0: all)");
    DAGE_OPTION(max_distance_factor, "spacings", "Drop faces farther than this from the cloud");
    DAGE_OPTION(max_edge_factor, "spacings", "Drop faces with a longer edge (Poisson: at least 2 x poisson_sm_radius; 0: off)");
    DAGE_OPTION(keep_components, "count", "Keep the N largest connected components (0: all)");
    DAGE_OPTION(obj, "", "Also write mesh.obj");
    DAGE_OPTION(grid_max_rel_depth_jump, "fraction", "grid: no quad across a relative depth jump larger than this");
  }
};

}  // namespace dage
