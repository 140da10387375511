// The staged pipeline: the stages of stage_registry.h run in order over one workspace. A stage
// runs when its key differs from the one in the manifest, or when --from names it or an earlier
// stage. The key hashes the stage's name, algorithm version, the program version, its whole
// options (every field of its sections), the contents of every external input its options name
// (unit "path"), and the digests of the earlier stages' outputs.
#pragma once
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pipeline/pipeline_options.h"

namespace dage {

struct StageOutcome {
  std::string stage;
  std::string status;   // "ran", "up-to-date", "skipped", "would-run" (dry run)
  double seconds = 0;
};

// Runs (or, with run.dry_run, only plans) the stages over the workspace; throws dage::Error on
// failure (the failed stage is recorded in the manifest; finished stages stay finished).
std::vector<StageOutcome> RunPipeline(PipelineOptions& opt, const RunOptions& run);

// The version that enters every key (DAGE_VERSION; tests may override it).
std::string ProgramVersion();
void OverrideProgramVersionForTesting(const std::string& version);

// Loads the options recorded for every finished stage of the workspace's manifest into opt
// (stage commands start from what the workspace was made with). Missing manifest: no change.
void LoadRecordedOptions(const std::string& workspace, PipelineOptions& opt);

// Set by a SIGINT handler: stages stop at the next frame boundary.
bool InterruptRequested();
void RequestInterrupt();

}  // namespace dage
