// The refine stage as a pipeline object (see base/stage.h).
#pragma once
#include <memory>

#include "base/stage.h"
#include "stages/refine/refine_options.h"

namespace dage {
std::unique_ptr<Stage> MakeRefineStage(RefineOptions& options);
}  // namespace dage
