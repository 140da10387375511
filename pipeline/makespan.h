// The makespan of a run on N nodes, projected from its measured unit times (the manifest's unit
// records of a run through dage run-unit; a stage without them counts as one unit of its
// measured time). Each phase is a barrier: it starts when the one before has finished (as the
// Slurm executor chains them). Units of a phase with many units take one core each and are
// placed longest first on the least loaded core; a one-unit phase (mapping, a stage's Run)
// takes a node and runs as long as it did when measured. Every unit also waits the cluster's
// start latency (scheduling, process start) once, measured from the run's records.
#pragma once
#include <string>
#include <vector>

namespace dage {

struct MakespanOptions {
  std::vector<int> nodes;       // node counts to project
  int images = 0;               // project to this many images (0: as measured) [count]
  int cores_per_node = 0;       // 0: this machine's cores [count]
  // A one-unit phase's time grows as (images / measured images)^serial_exponent: 1 is the
  // optimistic case (retrieval-limited matching, local bundle adjustment), mapping with global
  // bundle adjustments grows faster.
  double serial_exponent = 1.0;
  // Added to every unit: the time from a job becoming runnable to its unit starting [s].
  // Negative: measured, as the median gap between the last unit of a phase and the first of the
  // next one in the run's records (0 for a run without them).
  double job_latency = -1;
  // Units of a many-unit phase run one after another by one task, which waits the start
  // latency once (--slurm-units-per-task) [count].
  int units_per_task = 1;
};

// A Markdown report: the phases as measured and as projected, the critical path, and the
// makespan for each node count.
std::string ProjectMakespan(const std::string& workspace, const MakespanOptions& opt);

// The makespan of units (seconds) on `slots` cores, longest first onto the least loaded.
double ListScheduleMakespan(std::vector<double> units, int slots);

}  // namespace dage
