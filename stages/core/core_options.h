// Options of the core stage: which core runs, what is known of the cameras, and each core's own.
#pragma once
#include <string>

#include "base/options_model.h"
#include "stages/core/chunks/chunk_options.h"
#include "stages/core/classical/options.h"
#include "stages/core/dage_core_options.h"

namespace dage {

struct CoreOptions {
  std::string type = "classical";
  std::string intrinsics;
  std::string poses;
  // The classical core's matching as units of work (dage run-unit, --executor slurm): one unit
  // per this many images, the candidate pairs dealt out to them in turn.
  int images_per_matching_unit = 8;
  ClassicalOptions classical;
  DageCoreOptions dage;
  ChunkOptions chunks;
  template <class V> void Visit(V&& v) {
    DAGE_OPTION(type, "classical|dage", "Core: classical (weights-free) or dage (the network)");
    DAGE_OPTION(intrinsics, "path", "Known intrinsics kept fixed: fx,fy,cx,cy in pixels at the original resolution, or a file holding them");
    DAGE_OPTION(poses, "path", "Known camera poses: a COLMAP model or any dataset folder --gt reads; features are triangulated with them fixed "
                               "(COLMAP's point_triangulator) and the intrinsics come from it unless --intrinsics is given");
    DAGE_OPTION(images_per_matching_unit, "count", "Classical core: one matching unit of work per this many images (units run apart with --executor slurm)");
  }
};

}  // namespace dage
