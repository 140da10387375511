// The staged pipeline: ingest -> core -> refine -> fuse -> mesh -> export -> eval over one
// workspace. A stage runs when its key (its parameters plus the checksums of the outputs it
// reads) differs from the one in the manifest, or when --from names it or an earlier stage.
#pragma once
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pipeline/stage_options.h"
#include "pipeline/workspace.h"

namespace dage {

extern const std::vector<std::string> kStageOrder;

struct StageOutcome {
  std::string stage;
  std::string status;   // "ran", "up-to-date", "skipped", "not-requested"
  double seconds = 0;
};

// Runs the stages of opt over the workspace; throws dage::Error on failure (the failed stage is
// recorded in the manifest; finished stages stay finished).
std::vector<StageOutcome> RunPipeline(const PipelineOptions& opt);

// The parameters of a stage as hashed into its key (exposed for tests).
nlohmann::json StageParams(const std::string& stage, const PipelineOptions& opt);

// Set by a SIGINT handler: stages stop at the next frame boundary.
bool InterruptRequested();
void RequestInterrupt();

}  // namespace dage
