// The export stage as a pipeline object (see base/stage.h).
#pragma once
#include <memory>

#include "base/stage.h"
#include "stages/export/export_options.h"

namespace dage {
std::unique_ptr<Stage> MakeExportStage(ExportOptions& options);
}  // namespace dage
