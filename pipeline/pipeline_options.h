// The options of every stage, gathered: what a run is configured by (flags, config file,
// manifest). Which stage owns which section is declared by the stages (stage_registry.h).
#pragma once
#include "pipeline/slurm_executor.h"
#include <string>

#include "stages/core/core_options.h"
#include "stages/eval/eval_options.h"
#include "stages/export/export_options.h"
#include "stages/fuse/fuse_options.h"
#include "stages/ingest/ingest_options.h"
#include "stages/mesh/mesh_options.h"
#include "stages/refine/refine_options.h"

namespace dage {

struct PipelineOptions {
  IngestOptions ingest;
  CoreOptions core;
  RefineOptions refine;
  FuseOptions fuse;
  MeshOptions mesh;
  ExportOptions exporter;
  EvalOptions eval;
};

// How one invocation runs the stages; none of it changes a result, so none of it is keyed.
struct RunOptions {
  std::string workspace;              // -o
  std::string from_stage;             // re-run from this stage on ("" = only what changed)
  std::string until_stage = "eval";   // stop after this stage
  bool reuse_earlier_stages = false;  // stage commands: earlier finished stages are taken as they are
  bool dry_run = false;               // only report what would run
  // Where the stages' units run: "local" (this process) or "slurm" (job arrays, see
  // slurm_executor.h). Both give the same outputs, so neither enters a stage's key.
  std::string executor = "local";
  SlurmOptions slurm;
};

}  // namespace dage
