// A test double for chunked reconstruction: a "core" that answers from a synthetic scene's exact
// ground truth, each chunk in its own random Sim(3) gauge, with pose drift that grows along the
// chunk and noise on the pointmaps, so stitching, loop closure and the pose graph can be measured
// against exact answers. Not a user-facing core.
#pragma once
#include <string>

#include "stages/core/chunks/chunked_run.h"

namespace dage {

struct GroundTruthCoreNoise {
  double depth_sigma = 0.01;           // relative depth noise per pixel
  double jitter_deg = 0.2;             // independent rotation noise per frame, degrees
  double jitter = 0.01;                // independent camera-centre noise per frame, metres
  double drift_deg_per_frame = 0.01;   // rotation drift along a chunk (about a random axis), degrees
  double drift_per_frame = 0.0005;     // translation drift along a chunk, metres
  double scale_drift_per_frame = 0.0005;  // relative scale drift along a chunk
  bool metric = false;                // true: the gauge keeps scale 1 (a metric core)
  uint32_t seed = 1;
};

// The scene folder is one WriteSyntheticScene wrote; depth maps are read when a chunk needs them.
ChunkSolver MakeGroundTruthCore(const std::string& scene_dir, const GroundTruthCoreNoise& noise);

}  // namespace dage
