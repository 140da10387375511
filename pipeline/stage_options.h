// Options of every stage, gathered for the pipeline and the CLI.
#pragma once
#include <string>

#include "stages/core/classical/options.h"
#include "stages/core/dage_core_options.h"
#include "stages/eval/eval_options.h"
#include "stages/export/export_options.h"
#include "stages/fuse/fuse_options.h"
#include "stages/ingest/ingest.h"
#include "stages/mesh/mesh_options.h"
#include "stages/refine/refine_options.h"

namespace dage {

struct PipelineOptions {
  std::string input;                 // folder of images or a video
  std::string workspace;             // output folder
  std::string from_stage;            // re-run from this stage ("" = only what changed)
  std::string until_stage = "eval";  // stop after this stage
  bool reuse_earlier_stages = false; // stage commands: earlier finished stages are taken as they are
  std::string core = "classical";    // classical | dage
  IngestOptions ingest;
  ClassicalOptions classical;
  DageCoreOptions dage;
  bool refine = false;
  RefineOptions refine_opt;
  FuseOptions fuse;
  MeshOptions mesh;
  ExportOptions exporter;
  EvalOptions eval;                  // eval.gt empty: eval skipped
};

}  // namespace dage
