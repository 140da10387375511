#include "pipeline/stage_plan.h"

#include <chrono>
#include <filesystem>

#include "base/atomic_file.h"
#include "base/error.h"
#include "base/fault.h"
#include "pipeline/pipeline.h"
#include "scene/json_utils.h"

namespace dage {
namespace fs = std::filesystem;
namespace {

// The file or folder a path option names: "DIR?every=4" names DIR (the query is an option of
// the reader and stays in the options JSON).
std::string PathPart(const std::string& value) { return value.substr(0, value.find('?')); }

}  // namespace

StageKey ComputeStageKey(Stage& stage, const std::string& upstream, FileHashCache& cache) {
  StageKey k;
  k.options = nlohmann::json::object();
  k.inputs = nlohmann::json::object();
  nlohmann::json keyed = nlohmann::json::object();
  for (const auto& sec : stage.Options()) {
    nlohmann::json recorded = sec.ToJson(), hashed = recorded;
    for (const auto& f : sec.fields) {
      if (!f.IsPath()) continue;
      const std::string value = *std::get<std::string*>(f.ref);
      const std::string path = PathPart(value);
      // The contents enter the key, not the name: the same file elsewhere is the same input.
      const std::string digest = HashPathContents(path, &cache);
      k.inputs[sec.name + "." + f.name] = digest;
      hashed[f.name] = value.empty() ? "" : digest + value.substr(path.size());
      if (!path.empty()) recorded[f.name] = fs::absolute(path).lexically_normal().string() + value.substr(path.size());
    }
    k.options[sec.name] = recorded;
    keyed[sec.name] = hashed;
  }
  const nlohmann::json src = {{"stage", stage.Name()}, {"algorithm_version", stage.AlgorithmVersion()}, {"program_version", ProgramVersion()},
                              {"options", keyed}, {"upstream", upstream}};
  k.key = HashBytes(src.dump());
  return k;
}

std::string UpstreamDigest(const StageList& stages, int si, const Workspace& ws) {
  std::string upstream;
  for (int j = 0; j < si; ++j)
    if (stages[j]->Enabled()) upstream += "|" + stages[j]->Name() + ":" + ws.OutputDigest(stages[j]->Name());
  return upstream;
}

std::string PredictionDirBefore(const StageList& stages, int si, const Workspace& ws) {
  std::string dir;
  for (int j = 0; j < si; ++j)
    if (stages[j]->Enabled() && fs::exists(ws.Dir(stages[j]->Name()) + "/prediction.json")) dir = ws.Dir(stages[j]->Name());
  return dir;
}

bool StageIsCurrent(const Workspace& ws, const std::string& stage, const std::string& key, bool forced, bool reuse_earlier) {
  if (forced) return false;
  return ws.IsUpToDate(stage, key) || (reuse_earlier && ws.Status(stage) == "done");
}

std::string StageWorkRoot(const std::string& workspace, const std::string& stage) { return workspace + "/" + stage + ".work"; }

std::string PrepareStageWorkDir(const std::string& workspace, const std::string& stage, const std::string& key) {
  const std::string root = StageWorkRoot(workspace, stage), dir = root + "/" + key.substr(0, 16);
  std::error_code ec;
  if (fs::exists(root))
    for (const auto& e : fs::directory_iterator(root, ec)) {
      const std::string name = e.path().filename().string();
      if (e.path().string() != dir && name != "plan.json" && name != "logs") fs::remove_all(e.path(), ec);
    }
  return dir;
}

void CompleteUnitPlan(UnitPlan& plan, const StageList& stages, int si, Workspace& ws, const StageKey* known) {
  Stage& stage = *stages[si];
  const StageKey key = known ? *known : ComputeStageKey(stage, UpstreamDigest(stages, si, ws), ws.HashCache());
  plan.planned = true;
  plan.planned_at = WallClockNow();
  plan.key = key.key;
  plan.params = key.options;
  plan.inputs = key.inputs;
  plan.prediction_dir = PredictionDirBefore(stages, si, ws);
  plan.up_to_date = StageIsCurrent(ws, stage.Name(), key.key, plan.forced, plan.reuse_earlier);
  plan.out_dir = plan.work_dir = "";
  if (!plan.up_to_date) {
    plan.out_dir = ws.Dir(stage.Name()) + ".partial";
    plan.work_dir = PrepareStageWorkDir(ws.Root(), stage.Name(), key.key);
    fs::create_directories(plan.work_dir);
  }
  WriteUnitPlan(plan);
}

bool PlannedStageCommitted(const UnitPlan& plan) {
  const std::string mpath = plan.workspace + "/manifest.json";
  if (!fs::exists(mpath)) return false;
  try {
    const nlohmann::json st = ReadJsonFile(mpath).at("stages");
    return st.contains(plan.stage) && st[plan.stage].value("status", "") == "done" && st[plan.stage].value("key", "") == plan.key;
  } catch (const std::exception&) {
    return false;
  }
}

void CommitPlannedStage(const UnitPlan& plan) {
  Workspace ws(plan.workspace);
  const std::string final_dir = ws.Dir(plan.stage);
  std::error_code ec;
  // The Run's record exists, so the outputs are complete: in .partial, or already swapped in
  // by a commit that was killed before it recorded them.
  if (fs::exists(plan.out_dir)) {
    fs::remove_all(final_dir, ec);
    fs::rename(plan.out_dir, final_dir, ec);
    if (ec) Fail(final_dir, "cannot move stage output into place: " + ec.message(), "check the workspace is writable");
    SyncDirectory(ws.Root());
  }
  FaultPoint("commit");
  const double seconds = WallClockNow() - plan.planned_at;
  ws.MarkDone(plan.stage, plan.key, plan.params, plan.inputs, ListStageFiles(ws.Root(), plan.stage), seconds, CollectUnitRecords(plan.work_dir));
  fs::remove_all(plan.work_dir, ec);
}

}  // namespace dage
