// Runs a stage's units as Slurm jobs: each phase of Stage::Phases as one job array (one task
// per unit, one CPU each), then the stage's Run as one job on a whole node, chained with
// --dependency=afterok and --kill-on-invalid-dep=yes. Every task runs `dage run-unit WS STAGE
// UNIT`. The driver polls squeue, reads the units' own records for what is done, resubmits the
// units whose task failed or was cancelled (and the phases after them) up to max_attempts, and
// stops naming the unit and its log when one keeps failing.
#pragma once
#include <string>

#include "base/stage.h"
#include "pipeline/units.h"

namespace dage {

struct SlurmOptions {
  std::string partition;    // sbatch --partition ("" = the cluster's default)
  int max_parallel = 0;     // at most this many tasks of one array at once (0 = no limit)
  std::string extra_args;   // more sbatch arguments, split at spaces (--slurm-args)
  int max_attempts = 3;     // runs of one unit before the run stops [count]
  double poll_seconds = 2;  // squeue interval [s]
};

// Checks that the compute nodes see the workspace: a marker written here must be read by a
// probe job. Fails naming the workspace when it is not.
void ProbeSlurmWorkspace(const std::string& workspace, const SlurmOptions& opt);

// Runs every unit of the planned stage (the plan is written first) and returns when its Run is
// done, its outputs in plan.out_dir.
void RunStageOnSlurm(Stage& stage, const UnitPlan& plan, const SlurmOptions& opt);

}  // namespace dage
