// A stage's units run as separate processes (dage run-unit WS STAGE UNIT), on this machine or
// on cluster nodes that see the workspace: the plan the driver writes before it starts them,
// and the record each unit leaves when it finishes.
//   <ws>/<stage>.work/plan.json             what a unit process needs (options, folders, key)
//   <work_dir>/units/<phase>-<i>.json        unit i of phase done (host, start, end, seconds)
//   <work_dir>/units/finish.json             the stage's Run done (its outputs in out_dir)
//   <work_dir>/logs/<phase>-<i>.log          the unit's log (kept when the stage fails)
// A unit is named "PHASE:I" (a phase of Stage::Phases) or "finish" (Stage::Run).
#pragma once
#include <nlohmann/json.hpp>
#include <string>

namespace dage {

struct UnitPlan {
  std::string stage, key;
  std::string workspace, out_dir, prediction_dir, work_dir;
  nlohmann::json options;  // every option section (the stage and what it reads of the others)
};

struct UnitId {
  std::string phase;  // "finish": the stage's Run
  int index = 0;
  std::string Name() const { return phase == "finish" ? phase : phase + ":" + std::to_string(index); }
  std::string FileStem() const { return phase == "finish" ? phase : phase + "-" + std::to_string(index); }
};
// Parses "PHASE:I" or "finish"; fails naming the argument.
UnitId ParseUnitId(const std::string& name);

std::string UnitPlanPath(const std::string& workspace, const std::string& stage);
void WriteUnitPlan(const UnitPlan& plan);
UnitPlan ReadUnitPlan(const std::string& workspace, const std::string& stage);

std::string UnitRecordPath(const std::string& work_dir, const UnitId& u);
std::string UnitLogPath(const std::string& work_dir, const UnitId& u);
bool UnitDone(const std::string& work_dir, const UnitId& u);
// start, end: seconds since the epoch (wall clock, comparable across the nodes).
void RecordUnitDone(const std::string& work_dir, const UnitId& u, double start, double end);
// Every record under work_dir: {"PHASE": [{"unit", "host", "start", "end", "seconds"}, ...]}
// ordered by unit; null when there is none.
nlohmann::json CollectUnitRecords(const std::string& work_dir);

// dage run-unit: runs one unit of the stage planned in the workspace. Returns the exit code.
int RunUnitCommand(const std::string& workspace, const std::string& stage, const std::string& unit);

}  // namespace dage
