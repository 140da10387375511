// The ingest stage as a pipeline object (see base/stage.h).
#pragma once
#include <memory>

#include "base/stage.h"
#include "stages/ingest/ingest_options.h"

namespace dage {
std::unique_ptr<Stage> MakeIngestStage(IngestOptions& options);
}  // namespace dage
