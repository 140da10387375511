// A stage's units run as separate processes (dage run-unit WS STAGE UNIT), on this machine or
// on cluster nodes that see the workspace: the plan the driver writes before it submits them,
// and the record each unit leaves when it finishes.
//   <ws>/<stage>.work/plan.json             what a unit process needs (options, folders, key)
//   <ws>/<stage>.work/logs/<unit>.log        the unit's log (kept when the stage fails)
//   <work_dir>/units/<phase>-<i>.json        unit i of phase done (host, start, end, seconds)
//   <work_dir>/units/finish.json             the stage's Run done (its outputs in out_dir)
// A unit is named "PHASE:I" (a phase of Stage::Phases; "PHASE:A-B" runs units A..B in turn), "finish" (Stage::Run, then the commit
// of the stage into the workspace) or "plan". A plan is written pending (options only) when
// the stages before it have not finished yet; the unit "plan", run after them, completes it
// (key, up to date or not, folders), so whole chains of stages can wait in a cluster's queue.
#pragma once
#include <nlohmann/json.hpp>
#include <string>

namespace dage {

struct UnitPlan {
  std::string stage, workspace;
  nlohmann::json options;     // every option section (the stage and what it reads of the others)
  std::string token;          // names the driver's run: a plan left by another run is not taken
  bool forced = false;        // --from names this stage or an earlier one: it runs
  bool reuse_earlier = false;  // a finished stage is taken as it is (stage commands)
  // Filled in by planning:
  bool planned = false;
  bool up_to_date = false;  // nothing to do: its units and finish return at once
  std::string key;
  nlohmann::json params, inputs;  // what the manifest records (StageKey::options, inputs)
  std::string out_dir, prediction_dir, work_dir;
  double planned_at = 0;  // wall clock [s since the epoch]: the stage's time runs from here
};

struct UnitId {
  std::string phase;  // "finish": the stage's Run and commit; "plan": its planning
  int index = 0;
  // The stage's one-unit steps are named without an index.
  bool Single() const { return phase == "finish" || phase == "plan"; }
  std::string Name() const { return Single() ? phase : phase + ":" + std::to_string(index); }
  std::string FileStem() const { return Single() ? phase : phase + "-" + std::to_string(index); }
};
// Parses "PHASE:I", "finish" or "plan", and with `last` also "PHASE:FIRST-LAST" (*last: LAST,
// or -1 for a single unit); fails naming the argument.
UnitId ParseUnitId(const std::string& name, int* last = nullptr);

std::string UnitPlanPath(const std::string& workspace, const std::string& stage);
void WriteUnitPlan(const UnitPlan& plan);
UnitPlan ReadUnitPlan(const std::string& workspace, const std::string& stage);

// Wall-clock seconds since the epoch: unit records' start and end, comparable across nodes.
double WallClockNow();

std::string UnitRecordPath(const std::string& work_dir, const UnitId& u);
std::string UnitLogPath(const std::string& workspace, const std::string& stage, const UnitId& u);
bool UnitDone(const std::string& work_dir, const UnitId& u);
// start, end: seconds since the epoch (wall clock, comparable across the nodes); task_first:
// the first unit of the range one task ran it in (-1: run alone).
void RecordUnitDone(const std::string& work_dir, const UnitId& u, double start, double end, int task_first = -1);
// Every record under work_dir: {"PHASE": [{"unit", "host", "start", "end", "seconds"}, ...]}
// ordered by unit; null when there is none.
nlohmann::json CollectUnitRecords(const std::string& work_dir);

// dage run-unit: runs one unit (or a range of units of one phase, in turn) of the stage planned
// in the workspace. Returns the exit code.
int RunUnitCommand(const std::string& workspace, const std::string& stage, const std::string& unit);

}  // namespace dage
