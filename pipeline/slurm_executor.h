// Runs a chain of stages' units as Slurm jobs, all submitted at once: per stage its planning
// unit (one task: the key, now that the stages before it are done), each phase of
// Stage::Phases as one job array (one task per unit, one CPU each), then its Run and commit as
// one job on a whole node; every job after the one before it, with --dependency=afterok and
// --kill-on-invalid-dep=yes. Every task runs `dage run-unit WS STAGE UNIT`. The driver polls
// squeue, reads the units' own records (and the manifest, for committed stages) for what is
// done, resubmits the units whose task failed or was cancelled (and every job after them) up to
// max_attempts, and stops naming the unit and its log when one keeps failing.
#pragma once
#include <string>
#include <vector>

#include "base/stage.h"
#include "pipeline/units.h"

namespace dage {

struct SlurmOptions {
  std::string partition;    // sbatch --partition ("" = the cluster's default)
  int max_parallel = 0;     // at most this many tasks of one array at once (0 = no limit)
  std::string extra_args;   // more sbatch arguments, split at spaces (--slurm-args)
  int max_attempts = 3;     // runs of one unit before the run stops [count]
  double poll_seconds = 2;  // squeue interval [s]
  // Consecutive units of a phase run by one array task, one after another [count]: task g runs
  // units g*K .. g*K+K-1 (those not done). More than 1 when units are short next to the
  // cluster's time to start a task.
  int units_per_task = 1;
};

// The jobs a driver submitted for a workspace ({"<id>": "<job name>"}), removed when its run
// ends; a driver that was killed leaves it behind with its jobs in the queue.
inline constexpr const char* kSlurmJobsRecord = ".slurm-jobs.json";

// A random token naming one run (the probe's marker, the plans of one driver's chain).
std::string NewRunToken();

// Cancels the jobs an earlier driver of this workspace left queued or running (those that
// still carry their recorded names) and waits until they are gone, so that no two runs' units
// write the same files. Their finished units are kept.
void CancelSlurmJobsOfAnEarlierRun(const std::string& workspace);

// Checks that the compute nodes see the workspace: a marker written here must be read by a
// probe job. Fails naming the workspace when it is not.
void ProbeSlurmWorkspace(const std::string& workspace, const SlurmOptions& opt);

struct StageOutcome;

// A stage of the chain: its plan is written (pending, or planned for the first), its phases
// counted from the earlier stages' outputs.
struct ChainStage {
  std::string stage;
  std::vector<WorkPhase> phases;
};

// Runs the chain's stages in order on the cluster and returns when the last is committed to
// the manifest: per stage "ran" (with the seconds recorded) or "up-to-date". On failure the
// jobs are cancelled, the stage is recorded as failed, and the error is thrown. token: the
// plans' (a plan of another run is never taken for done).
std::vector<StageOutcome> RunChainOnSlurm(const std::vector<ChainStage>& chain, const std::string& workspace, const std::string& token,
                                          const SlurmOptions& opt);

}  // namespace dage
