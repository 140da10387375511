// The fuse stage as a pipeline object (see base/stage.h).
#pragma once
#include <memory>

#include "base/stage.h"
#include "stages/fuse/fuse_options.h"

namespace dage {
std::unique_ptr<Stage> MakeFuseStage(FuseOptions& options);
}  // namespace dage
