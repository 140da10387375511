// Options of the mesh stage (CGAL surface reconstruction).
#pragma once
#include <string>

namespace dage {

struct MeshOptions {
  std::string method = "poisson";     // poisson | advancing-front | scale-space | grid
  double poisson_spacing_factor = 1.0; // Poisson: multiple of the average point spacing
  double poisson_sm_angle = 20.0;     // Poisson mesher: minimum triangle angle, degrees
  double poisson_sm_radius = 30.0;    // Poisson mesher: max triangle size, multiples of spacing
  double poisson_sm_distance = 0.375; // Poisson mesher: surface approximation, multiples of spacing
  double max_distance_factor = 3.0;   // drop faces farther than this many spacings from the cloud
  double max_edge_factor = 8.0;       // drop faces with an edge longer than this many spacings
                                      // (Poisson: at least 2 x poisson_sm_radius, its own size bound)
  int keep_components = 1;            // keep the N largest connected components (0 = all)
  bool obj = false;                   // also write mesh.obj
};

}  // namespace dage
