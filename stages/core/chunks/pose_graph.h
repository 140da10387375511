// A Sim(3) pose graph over chunks (Ceres): one world-from-chunk similarity per chunk, edges that
// measure one chunk in another's coordinates (consecutive overlaps, verified loops), solved by
// Levenberg-Marquardt with the first chunk holding the gauge.
#pragma once
#include <string>
#include <vector>

#include "fusion/alignment.h"

namespace dage {

struct PoseGraphEdge {
  int a = 0, b = 0;
  Sim3 b_to_a;             // measured: x_a = b_to_a(x_b)
  double length = 1.0;     // chunk a's yardstick (median depth): translation errors are relative to it
  double weight = 1.0;
  bool robust = false;     // Huber loss (loops): a wrong edge cannot pull the whole graph
};

struct PoseGraphOptions {
  bool with_scale = true;     // false: SE(3) (metric cores), scales held at 1
  double huber_delta = 0.01;  // robust edges: residual (radians, log-scale, relative translation) where the loss turns linear
  int max_iterations = 100;
};

struct PoseGraphResult {
  std::vector<Sim3> world_from_chunk;
  std::vector<double> edge_error_before, edge_error_after;  // norm of each edge's residual
  int iterations = 0;
};

// initial: world-from-chunk of every chunk (chunk 0 is kept as given).
PoseGraphResult SolvePoseGraph(const std::vector<Sim3>& initial, const std::vector<PoseGraphEdge>& edges, const PoseGraphOptions& options);

// The residual of one edge for the given chunk similarities: rotation angle (radians), log of the
// scale, translation over the edge's length, as one 7-vector norm.
double EdgeError(const Sim3& world_from_a, const Sim3& world_from_b, const PoseGraphEdge& edge);

}  // namespace dage
