// The core stage as a pipeline object (see base/stage.h).
#pragma once
#include <memory>

#include "base/stage.h"
#include "stages/core/core_options.h"

namespace dage {
std::unique_ptr<Stage> MakeCoreStage(CoreOptions& options);
}  // namespace dage
