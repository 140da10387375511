#include "pipeline/units.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <map>

#include "base/error.h"
#include "base/fault.h"
#include "base/json_file.h"
#include "base/path_exists.h"
#include "pipeline/pipeline_options.h"
#include "pipeline/stage_plan.h"
#include "pipeline/stage_registry.h"
#include "pipeline/workspace.h"
#include "scene/json_utils.h"

namespace dage {
namespace fs = std::filesystem;
namespace {

std::string HostName() {
  char buf[256] = {0};
  if (gethostname(buf, sizeof buf - 1) != 0) return "unknown";
  return buf;
}

}  // namespace

UnitId ParseUnitId(const std::string& name, int* last) {
  if (last) *last = -1;
  if (name == "finish" || name == "plan") return {name, 0};
  const size_t colon = name.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == name.size())
    Fail(name, "is not a unit name", "give PHASE:INDEX (e.g. photometric:3), PHASE:FIRST-LAST, finish or plan");
  UnitId u{name.substr(0, colon), 0};
  const std::string idx = name.substr(colon + 1);
  const size_t dash = idx.find('-');
  const auto number = [&](const std::string& text) {
    size_t used = 0;
    const int v = std::stoi(text, &used);
    if (used != text.size() || v < 0 || text[0] == '+') throw std::invalid_argument(text);
    return v;
  };
  try {
    u.index = number(idx.substr(0, dash));
    if (dash != std::string::npos) {
      if (!last) throw std::invalid_argument(idx);
      *last = number(idx.substr(dash + 1));
      if (*last < u.index) throw std::invalid_argument(idx);
    }
  } catch (const std::exception&) {
    Fail(name, "has no unit index (or range FIRST-LAST, FIRST <= LAST) after ':'", "give PHASE:INDEX or PHASE:FIRST-LAST with indices >= 0");
  }
  return u;
}

std::string UnitPlanPath(const std::string& workspace, const std::string& stage) { return StageWorkRoot(workspace, stage) + "/plan.json"; }

void WriteUnitPlan(const UnitPlan& p) {
  fs::create_directories(fs::path(UnitPlanPath(p.workspace, p.stage)).parent_path());
  WriteJsonFile(UnitPlanPath(p.workspace, p.stage), {{"stage", p.stage},
                                                     {"workspace", p.workspace},
                                                     {"options", p.options},
                                                     {"token", p.token},
                                                     {"forced", p.forced},
                                                     {"reuse_earlier", p.reuse_earlier},
                                                     {"planned", p.planned},
                                                     {"up_to_date", p.up_to_date},
                                                     {"key", p.key},
                                                     {"params", p.params},
                                                     {"inputs", p.inputs},
                                                     {"out_dir", p.out_dir},
                                                     {"prediction_dir", p.prediction_dir},
                                                     {"work_dir", p.work_dir},
                                                     {"planned_at", p.planned_at}});
}

UnitPlan ReadUnitPlan(const std::string& workspace, const std::string& stage) {
  const std::string path = UnitPlanPath(workspace, stage);
  if (!PathExists(path))
    Fail(path, "is missing: no run of stage " + stage + " is planned in this workspace", "start the run with dage reconstruct ... --executor slurm");
  const nlohmann::json j = ReadJsonFile(path);
  UnitPlan p;
  try {
    p.stage = j.at("stage");
    p.workspace = j.at("workspace");
    p.options = j.at("options");
    p.token = j.at("token");
    p.forced = j.at("forced");
    p.reuse_earlier = j.at("reuse_earlier");
    p.planned = j.at("planned");
    p.up_to_date = j.at("up_to_date");
    p.key = j.at("key");
    p.params = j.at("params");
    p.inputs = j.at("inputs");
    p.out_dir = j.at("out_dir");
    p.prediction_dir = j.at("prediction_dir");
    p.work_dir = j.at("work_dir");
    p.planned_at = j.at("planned_at");
  } catch (const nlohmann::json::exception& e) {
    Fail(path, std::string("malformed unit plan (") + e.what() + ")", "re-run the driver command");
  }
  return p;
}

double WallClockNow() { return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count(); }

std::string UnitRecordPath(const std::string& work_dir, const UnitId& u) { return work_dir + "/units/" + u.FileStem() + ".json"; }
std::string UnitLogPath(const std::string& workspace, const std::string& stage, const UnitId& u) {
  return StageWorkRoot(workspace, stage) + "/logs/" + u.FileStem() + ".log";
}
bool UnitDone(const std::string& work_dir, const UnitId& u) { return PathExists(UnitRecordPath(work_dir, u)); }

void RecordUnitDone(const std::string& work_dir, const UnitId& u, double start, double end, int task_first) {
  fs::create_directories(work_dir + "/units");
  nlohmann::json r = {{"phase", u.phase}, {"unit", u.index}, {"host", HostName()}, {"start", start}, {"end", end}, {"seconds", end - start}};
  if (task_first >= 0) r["task_first"] = task_first;
  WriteJsonFile(UnitRecordPath(work_dir, u), r);
}

nlohmann::json CollectUnitRecords(const std::string& work_dir) {
  const std::string dir = work_dir + "/units";
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return nullptr;
  std::map<std::string, std::map<int, nlohmann::json>> by_phase;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.path().extension() != ".json" || e.path().filename().string().find(".tmp-") != std::string::npos) continue;
    try {
      const nlohmann::json r = ReadJsonFile(e.path().string());
      by_phase[r.at("phase").get<std::string>()][r.at("unit").get<int>()] = r;
    } catch (const std::exception&) {
      // A record that cannot be read counts as not done; nothing to report.
    }
  }
  if (by_phase.empty()) return nullptr;
  nlohmann::json out = nlohmann::json::object();
  for (auto& [phase, units] : by_phase) {
    nlohmann::json list = nlohmann::json::array();
    for (auto& [i, r] : units) {
      r.erase("phase");
      list.push_back(r);
    }
    out[phase] = list;
  }
  return out;
}

int RunUnitCommand(const std::string& workspace, const std::string& stage_name, const std::string& unit_name) {
  int unit_last = -1;
  const UnitId unit = ParseUnitId(unit_name, &unit_last);
  UnitPlan plan = ReadUnitPlan(workspace, stage_name);
  PipelineOptions opt;
  for (const auto& sec : AllOptionSections(opt))
    if (plan.options.contains(sec.name)) sec.FromJson(plan.options[sec.name], UnitPlanPath(workspace, stage_name));
  StageList stages = MakeStages(opt);
  int si = -1;
  for (size_t i = 0; i < stages.size(); ++i)
    if (stages[i]->Name() == stage_name) si = int(i);
  if (si < 0) Fail(stage_name, "is not a stage", "name one of the pipeline's stages");
  Stage* stage = stages[si].get();
  SetFaultStage(stage_name);
  if (unit.phase == "plan") {
    // The stages before it are done (the job waited for them): its key can be computed now.
    FaultPoint("plan");
    Workspace ws(plan.workspace);
    CompleteUnitPlan(plan, stages, si, ws);
    spdlog::info("stage {}: {}", stage_name, plan.up_to_date ? "up to date" : "planned, key " + plan.key.substr(0, 16));
    return 0;
  }
  if (!plan.planned)
    Fail(UnitPlanPath(workspace, stage_name), "is not planned yet, so unit " + unit.Name() + " cannot run", "run the unit plan of this stage first");
  if (plan.up_to_date) {
    spdlog::info("stage {} is up to date: unit {} has nothing to do", stage_name, unit.Name());
    return 0;
  }
  StageContext ctx{plan.workspace, plan.out_dir, plan.prediction_dir, plan.work_dir};
  if (unit.phase == "finish") {
    if (PlannedStageCommitted(plan)) {
      spdlog::info("stage {} is already committed", stage_name);
      return 0;
    }
    if (UnitDone(ctx.work_dir, unit)) {
      // A finish killed after its Run: the commit is what is left.
      spdlog::info("unit finish of stage {} is already done", stage_name);
      CommitPlannedStage(plan);
      return 0;
    }
    FaultPoint(unit.phase, unit.index);
    const double start = WallClockNow();
    spdlog::info("unit finish of stage {}: running", stage_name);
    // A finish that was killed may have left part of its outputs: start from an empty folder.
    std::error_code ec;
    fs::remove_all(ctx.out_dir, ec);
    fs::create_directories(ctx.out_dir);
    stage->Run(ctx);
    RecordUnitDone(ctx.work_dir, unit, start, WallClockNow());
    spdlog::info("unit finish of stage {}: done in {:.1f} s", stage_name, WallClockNow() - start);
    CommitPlannedStage(plan);
    return 0;
  }
  int phase_units = -1;
  for (const auto& ph : stage->Phases(ctx))
    if (ph.name == unit.phase) phase_units = ph.units;
  if (phase_units < 0) Fail(unit.Name(), "names no phase of stage " + stage_name, "see the phases in " + UnitPlanPath(workspace, stage_name));
  if (unit.index >= phase_units)
    Fail(unit.Name(), "is past the last unit of phase " + unit.phase + " (" + std::to_string(phase_units) + " units)", "give an index below that");
  // A range runs its units one after another (one cluster task for several short units); each
  // is recorded on its own, so a killed task redoes only the units it had not finished.
  const int last = std::min(unit_last < 0 ? unit.index : unit_last, phase_units - 1);
  for (int i = unit.index; i <= last; ++i) {
    const UnitId u{unit.phase, i};
    if (UnitDone(ctx.work_dir, u)) {
      spdlog::info("unit {} of stage {} is already done", u.Name(), stage_name);
      continue;
    }
    FaultPoint(u.phase, u.index);
    const double start = WallClockNow();
    spdlog::info("unit {} of stage {}: running", u.Name(), stage_name);
    stage->RunUnit(ctx, u.phase, u.index);
    RecordUnitDone(ctx.work_dir, u, start, WallClockNow(), unit_last < 0 ? -1 : unit.index);
    spdlog::info("unit {} of stage {}: done in {:.1f} s", u.Name(), stage_name, WallClockNow() - start);
  }
  return 0;
}

}  // namespace dage
