#include "pipeline/pipeline.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <filesystem>
#include <functional>

#include "base/atomic_file.h"
#include "base/content_hash.h"
#include "base/error.h"
#include "base/fault.h"
#include "base/progress.h"
#include "pipeline/cli_options.h"
#include "pipeline/slurm_executor.h"
#include "pipeline/stage_plan.h"
#include "pipeline/stage_registry.h"
#include "pipeline/units.h"
#include "pipeline/workspace.h"

namespace dage {
namespace fs = std::filesystem;

namespace {

std::string& VersionOverride() {
  static std::string v;
  return v;
}

int StageIndex(const StageList& stages, const std::string& s) {
  for (size_t i = 0; i < stages.size(); ++i)
    if (stages[i]->Name() == s) return int(i);
  std::string names;
  for (const auto& st : stages) names += (names.empty() ? "" : ", ") + st->Name();
  Fail("--from/--until", "unknown stage '" + s + "'", "use one of " + names);
}

// Runs fn into "<stage>.partial" and swaps it in for "<stage>" when it succeeds, so a stage's
// folder is either its previous complete output or its new complete output.
void RunIntoStageDir(const Workspace& ws, const std::string& stage, const std::function<void(const std::string&)>& fn) {
  const std::string final_dir = ws.Dir(stage), partial = final_dir + ".partial";
  std::error_code ec;
  fs::remove_all(partial, ec);
  fs::create_directories(partial);
  FaultPoint("start");
  fn(partial);
  FaultPoint("end");
  fs::remove_all(final_dir, ec);
  fs::rename(partial, final_dir, ec);
  if (ec) Fail(final_dir, "cannot move stage output into place: " + ec.message(), "check the workspace is writable");
  SyncDirectory(ws.Root());
}

}  // namespace

std::string ProgramVersion() { return VersionOverride().empty() ? std::string(DAGE_VERSION) : VersionOverride(); }
void OverrideProgramVersionForTesting(const std::string& version) { VersionOverride() = version; }

bool InterruptRequested() { return Progress::InterruptRequested(); }
void RequestInterrupt() { Progress::RequestInterrupt(); }

void LoadRecordedOptions(const std::string& workspace, PipelineOptions& opt) {
  const std::string mpath = workspace + "/manifest.json";
  if (!fs::exists(mpath)) return;
  Workspace ws(workspace);
  const auto sections = AllOptionSections(opt);
  for (const auto& [stage, st] : ws.Manifest()["stages"].items()) {
    if (!st.contains("params") || !st["params"].is_object()) continue;
    for (const auto& [name, values] : st["params"].items())
      for (const auto& sec : sections)
        if (sec.name == name) sec.FromJson(values, mpath);
  }
}

namespace {

// The stages a cluster run submits at once, from stages[first] (which must run) on: up to
// `until`, and no further than a stage whose outputs later stages split their units by, when
// that stage has to run first.
int ChainEnd(const StageList& stages, int first, int until) {
  int last = first;
  while (last < until && !stages[last]->ShapesLaterUnits()) ++last;
  return last;
}

// A disabled stage leaves nothing behind, so no later stage reads a stale output of it.
void ForgetDisabledStage(Workspace& ws, const std::string& name) {
  if (ws.Status(name) == "skipped") return;
  std::error_code ec;
  fs::remove_all(ws.Dir(name), ec);
  ws.MarkSkipped(name, "not requested");
}

}  // namespace

std::vector<StageOutcome> RunPipeline(PipelineOptions& opt, const RunOptions& run) {
  if (run.workspace.empty()) Fail("-o", "no workspace folder given", "pass -o WS");
  StageList stages = MakeStages(opt);
  for (const auto& s : stages)
    for (const auto& sec : s->Options())
      for (const auto& f : sec.fields) CheckChoice(f, OptionDisplayName(sec.name + "." + f.name));
  for (const auto& s : stages) s->Check();
  CheckAcrossStages(opt);
  const int from = run.from_stage.empty() ? int(stages.size()) : StageIndex(stages, run.from_stage);
  const int until = StageIndex(stages, run.until_stage);
  if (run.executor != "local" && run.executor != "slurm") Fail("--executor", "unknown executor '" + run.executor + "'", "use local or slurm");
  // Before the workspace is read: a killed driver's jobs may still be changing it.
  if (run.executor == "slurm" && !run.dry_run) CancelSlurmJobsOfAnEarlierRun(run.workspace);
  Workspace ws(run.workspace);
  bool slurm_probed = false;  // the nodes were shown to see the workspace
  std::vector<StageOutcome> outcomes;
  bool upstream_changes = false;  // dry run: an earlier stage would run, so its outputs change
  for (int si = 0; si <= until; ++si) {
    Stage& stage = *stages[si];
    const std::string name = stage.Name();
    if (InterruptRequested()) Fail(run.workspace, "interrupted before stage " + name, "re-run the same command to resume");
    StageOutcome out{name, "", 0};
    if (!stage.Enabled()) {
      if (!run.dry_run) ForgetDisabledStage(ws, name);
      out.status = "skipped";
      outcomes.push_back(out);
      continue;
    }
    const StageKey key = ComputeStageKey(stage, UpstreamDigest(stages, si, ws), ws.HashCache());
    if (!upstream_changes && StageIsCurrent(ws, name, key.key, si >= from, run.reuse_earlier_stages)) {
      out.status = "up-to-date";
    } else if (run.dry_run) {
      out.status = "would-run";
      upstream_changes = true;
    } else if (run.executor == "slurm") {
      // This stage and the ones after it, as far as their units can be counted now, wait in the
      // cluster's queue at once: each stage's planning unit runs after the stage before it.
      const int last = ChainEnd(stages, si, until);
      if (!slurm_probed) {
        try {
          ProbeSlurmWorkspace(ws.Root(), run.slurm);
        } catch (const Error& e) {
          ws.MarkFailed(name, e.what());
          throw;
        }
      }
      slurm_probed = true;
      nlohmann::json options = nlohmann::json::object();
      for (const auto& sec : AllOptionSections(opt)) options[sec.name] = sec.ToJson();
      const std::string token = NewRunToken();
      std::vector<ChainStage> chain;
      for (int j = si; j <= last; ++j) {
        Stage& st = *stages[j];
        if (!st.Enabled()) {
          ForgetDisabledStage(ws, st.Name());
          continue;
        }
        UnitPlan plan;
        plan.stage = st.Name();
        plan.workspace = ws.Root();
        plan.options = options;
        plan.token = token;
        plan.forced = j >= from;
        plan.reuse_earlier = run.reuse_earlier_stages;
        // The first stage's inputs are all there: the driver plans it, and submits only the
        // units an earlier run did not finish. The others are planned on the cluster.
        if (j == si) CompleteUnitPlan(plan, stages, j, ws, &key);
        else WriteUnitPlan(plan);
        StageContext ctx{ws.Root(), "", "", ""};
        chain.push_back({st.Name(), st.Phases(ctx)});
      }
      const std::vector<StageOutcome> ran = RunChainOnSlurm(chain, ws.Root(), token, run.slurm);
      ws = Workspace(run.workspace);
      for (int j = si; j <= last; ++j)
        if (!stages[j]->Enabled()) outcomes.push_back({stages[j]->Name(), "skipped", 0});
        else
          for (const auto& o : ran)
            if (o.stage == stages[j]->Name()) outcomes.push_back(o);
      si = last;
      continue;
    } else {
      spdlog::info("stage {}: running", name);
      SetFaultStage(name);
      const auto t0 = std::chrono::steady_clock::now();
      StageContext ctx{ws.Root(), "", PredictionDirBefore(stages, si, ws), PrepareStageWorkDir(ws.Root(), name, key.key)};
      try {
        RunIntoStageDir(ws, name, [&](const std::string& dir) {
          ctx.out_dir = dir;
          stage.Run(ctx);
        });
      } catch (const Error& e) {
        ws.MarkFailed(name, e.what());
        SetFaultStage("");
        throw;
      }
      SetFaultStage("");
      const nlohmann::json units = CollectUnitRecords(ctx.work_dir);
      {
        std::error_code ec;
        fs::remove_all(StageWorkRoot(ws.Root(), name), ec);
      }
      out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      ws.MarkDone(name, key.key, key.options, key.inputs, ListStageFiles(ws.Root(), name), out.seconds, units);
      out.status = "ran";
    }
    outcomes.push_back(out);
  }
  // Stages after --until keep their records but will re-check their keys on the next run.
  return outcomes;
}

}  // namespace dage
