// The mesh stage as a pipeline object (see base/stage.h).
#pragma once
#include <memory>

#include "base/stage.h"
#include "stages/mesh/mesh_options.h"

namespace dage {
std::unique_ptr<Stage> MakeMeshStage(MeshOptions& options);
}  // namespace dage
