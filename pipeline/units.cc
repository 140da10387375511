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
#include "pipeline/stage_registry.h"
#include "scene/json_utils.h"

namespace dage {
namespace fs = std::filesystem;
namespace {

double WallNow() { return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count(); }

std::string HostName() {
  char buf[256] = {0};
  if (gethostname(buf, sizeof buf - 1) != 0) return "unknown";
  return buf;
}

}  // namespace

UnitId ParseUnitId(const std::string& name) {
  if (name == "finish") return {"finish", 0};
  const size_t colon = name.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == name.size())
    Fail(name, "is not a unit name", "give PHASE:INDEX (e.g. photometric:3) or finish");
  UnitId u{name.substr(0, colon), 0};
  try {
    size_t used = 0;
    u.index = std::stoi(name.substr(colon + 1), &used);
    if (used != name.size() - colon - 1 || u.index < 0) throw std::invalid_argument(name);
  } catch (const std::exception&) {
    Fail(name, "has no unit index after ':'", "give PHASE:INDEX with INDEX >= 0");
  }
  return u;
}

std::string UnitPlanPath(const std::string& workspace, const std::string& stage) { return workspace + "/" + stage + ".work/plan.json"; }

void WriteUnitPlan(const UnitPlan& p) {
  fs::create_directories(fs::path(UnitPlanPath(p.workspace, p.stage)).parent_path());
  WriteJsonFile(UnitPlanPath(p.workspace, p.stage), {{"stage", p.stage},
                                                     {"key", p.key},
                                                     {"workspace", p.workspace},
                                                     {"out_dir", p.out_dir},
                                                     {"prediction_dir", p.prediction_dir},
                                                     {"work_dir", p.work_dir},
                                                     {"options", p.options}});
}

UnitPlan ReadUnitPlan(const std::string& workspace, const std::string& stage) {
  const std::string path = UnitPlanPath(workspace, stage);
  if (!PathExists(path))
    Fail(path, "is missing: no run of stage " + stage + " is planned in this workspace", "start the run with dage reconstruct ... --executor slurm");
  const nlohmann::json j = ReadJsonFile(path);
  UnitPlan p;
  try {
    p.stage = j.at("stage");
    p.key = j.at("key");
    p.workspace = j.at("workspace");
    p.out_dir = j.at("out_dir");
    p.prediction_dir = j.at("prediction_dir");
    p.work_dir = j.at("work_dir");
    p.options = j.at("options");
  } catch (const nlohmann::json::exception& e) {
    Fail(path, std::string("malformed unit plan (") + e.what() + ")", "re-run the driver command");
  }
  return p;
}

std::string UnitRecordPath(const std::string& work_dir, const UnitId& u) { return work_dir + "/units/" + u.FileStem() + ".json"; }
std::string UnitLogPath(const std::string& work_dir, const UnitId& u) { return work_dir + "/logs/" + u.FileStem() + ".log"; }
bool UnitDone(const std::string& work_dir, const UnitId& u) { return PathExists(UnitRecordPath(work_dir, u)); }

void RecordUnitDone(const std::string& work_dir, const UnitId& u, double start, double end) {
  fs::create_directories(work_dir + "/units");
  WriteJsonFile(UnitRecordPath(work_dir, u),
                {{"phase", u.phase}, {"unit", u.index}, {"host", HostName()}, {"start", start}, {"end", end}, {"seconds", end - start}});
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
  const UnitId unit = ParseUnitId(unit_name);
  const UnitPlan plan = ReadUnitPlan(workspace, stage_name);
  PipelineOptions opt;
  for (const auto& sec : AllOptionSections(opt))
    if (plan.options.contains(sec.name)) sec.FromJson(plan.options[sec.name], UnitPlanPath(workspace, stage_name));
  StageList stages = MakeStages(opt);
  Stage* stage = nullptr;
  for (auto& s : stages)
    if (s->Name() == stage_name) stage = s.get();
  if (!stage) Fail(stage_name, "is not a stage", "name one of the pipeline's stages");
  StageContext ctx{plan.workspace, plan.out_dir, plan.prediction_dir, plan.work_dir};
  if (UnitDone(ctx.work_dir, unit)) {
    spdlog::info("unit {} of stage {} is already done", unit.Name(), stage_name);
    return 0;
  }
  SetFaultStage(stage_name);
  FaultPoint(unit.phase, unit.index);
  const double start = WallNow();
  spdlog::info("unit {} of stage {}: running", unit.Name(), stage_name);
  if (unit.phase == "finish") {
    // A finish that was killed may have left part of its outputs: start from an empty folder.
    std::error_code ec;
    fs::remove_all(ctx.out_dir, ec);
    fs::create_directories(ctx.out_dir);
    stage->Run(ctx);
  } else {
    bool known = false;
    for (const auto& ph : stage->Phases(ctx))
      if (ph.name == unit.phase) {
        known = true;
        if (unit.index >= ph.units)
          Fail(unit.Name(), "is past the last unit of phase " + ph.name + " (" + std::to_string(ph.units) + " units)", "give an index below that");
      }
    if (!known) Fail(unit.Name(), "names no phase of stage " + stage_name, "see the phases in " + UnitPlanPath(workspace, stage_name));
    stage->RunUnit(ctx, unit.phase, unit.index);
  }
  RecordUnitDone(ctx.work_dir, unit, start, WallNow());
  spdlog::info("unit {} of stage {}: done in {:.1f} s", unit.Name(), stage_name, WallNow() - start);
  return 0;
}

}  // namespace dage
