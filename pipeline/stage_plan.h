// What decides whether a stage runs and where its work goes, shared by the driver and by the
// planning unit that a cluster runs between two stages, so that both decide alike: the stage's
// key, the digests of the stages before it, whether it is up to date and its scratch folder;
// and the commit that moves a finished stage's outputs into place and records them.
#pragma once
#include <nlohmann/json.hpp>
#include <string>

#include "base/content_hash.h"
#include "base/stage.h"
#include "pipeline/units.h"
#include "pipeline/workspace.h"

namespace dage {

struct StageKey {
  std::string key;
  nlohmann::json options;  // as recorded in the manifest (paths made absolute)
  nlohmann::json inputs;   // "Section.field" -> digest of what it names
};

// The key of a stage: its name, algorithm version, the program version, every option of its
// sections, the contents of what its path options name, and upstream.
StageKey ComputeStageKey(Stage& stage, const std::string& upstream, FileHashCache& cache);

// "|ingest:<digest>|core:<digest>..." over the enabled stages before stages[si], from the
// manifest: a stage's key depends on the outputs it reads.
std::string UpstreamDigest(const StageList& stages, int si, const Workspace& ws);

// The folder of the latest prediction.json among the enabled stages before stages[si] ("" when
// none wrote one): a stage that changes poses passes them on to every stage after it.
std::string PredictionDirBefore(const StageList& stages, int si, const Workspace& ws);

// Up to date: finished with this key and its outputs intact, or (reuse_earlier) finished at
// all; never when forced (--from names it or an earlier stage).
bool StageIsCurrent(const Workspace& ws, const std::string& stage, const std::string& key, bool forced, bool reuse_earlier);

// "<ws>/<stage>.work": a stage's scratch, logs and plan while it runs.
std::string StageWorkRoot(const std::string& workspace, const std::string& stage);
// "<work root>/<key prefix>" (not created); the scratch of other keys is removed there (it cannot
// be resumed into this run), the plan and the logs are kept.
std::string PrepareStageWorkDir(const std::string& workspace, const std::string& stage, const std::string& key);

// Completes a pending plan of stages[si] (UnitPlan::planned false) from the workspace as it is
// now: its key (computed here unless `key` gives it), whether it is up to date, its folders
// (the scratch is created). Writes it.
void CompleteUnitPlan(UnitPlan& plan, const StageList& stages, int si, Workspace& ws, const StageKey* key = nullptr);

// After the stage's Run wrote plan.out_dir: swaps it in for the stage's folder, records the
// stage done in the manifest with its units' records, and removes its scratch. Safe to repeat
// after a kill at any point.
void CommitPlannedStage(const UnitPlan& plan);

// True when the manifest records the planned stage done with the plan's key.
bool PlannedStageCommitted(const UnitPlan& plan);

}  // namespace dage
