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

// The file or folder a path option names: "DIR?every=4" names DIR (the query is an option of
// the reader and stays in the options JSON).
std::string PathPart(const std::string& value) { return value.substr(0, value.find('?')); }

struct StageKey {
  std::string key;
  nlohmann::json options;  // as recorded in the manifest (paths made absolute)
  nlohmann::json inputs;   // "Section.field" -> digest of what it names
};

StageKey ComputeKey(Stage& stage, const std::string& upstream, FileHashCache& cache) {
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
  Workspace ws(run.workspace);
  bool slurm_probed = false;  // the nodes were shown to see the workspace
  std::vector<StageOutcome> outcomes;
  std::string upstream;         // digest of the outputs of the earlier stages that ran
  std::string prediction_dir;   // the latest prediction.json written by an earlier stage
  bool upstream_changes = false;  // dry run: an earlier stage would run, so its outputs change
  for (int si = 0; si <= until; ++si) {
    Stage& stage = *stages[si];
    const std::string name = stage.Name();
    if (InterruptRequested()) Fail(run.workspace, "interrupted before stage " + name, "re-run the same command to resume");
    StageOutcome out{name, "", 0};
    if (!stage.Enabled()) {
      // A skipped stage leaves nothing behind, so no later stage reads a stale output of it.
      if (!run.dry_run && ws.Status(name) != "skipped") {
        std::error_code ec;
        fs::remove_all(ws.Dir(name), ec);
        ws.MarkSkipped(name, "not requested");
      }
      out.status = "skipped";
      outcomes.push_back(out);
      continue;
    }
    const StageKey key = ComputeKey(stage, upstream, ws.HashCache());
    const bool current = !upstream_changes && ws.IsUpToDate(name, key.key);
    const bool reusable = run.reuse_earlier_stages && ws.Status(name) == "done";
    if (si < from && (current || (reusable && !upstream_changes))) {
      out.status = "up-to-date";
    } else if (run.dry_run) {
      out.status = "would-run";
      upstream_changes = true;
    } else {
      spdlog::info("stage {}: running", name);
      SetFaultStage(name);
      const auto t0 = std::chrono::steady_clock::now();
      StageContext ctx{ws.Root(), "", prediction_dir, ""};
      // Scratch of this key only: scratch of other options cannot be resumed into this run.
      const std::string work_root = ws.Dir(name) + ".work";
      ctx.work_dir = work_root + "/" + key.key.substr(0, 16);
      {
        std::error_code ec;
        if (fs::exists(work_root))
          for (const auto& e : fs::directory_iterator(work_root, ec))
            if (e.path().string() != ctx.work_dir) fs::remove_all(e.path(), ec);
      }
      try {
        RunIntoStageDir(ws, name, [&](const std::string& dir) {
          ctx.out_dir = dir;
          if (run.executor == "local") return stage.Run(ctx);
          if (!slurm_probed) ProbeSlurmWorkspace(ws.Root(), run.slurm);
          slurm_probed = true;
          nlohmann::json options = nlohmann::json::object();
          for (const auto& sec : AllOptionSections(opt)) options[sec.name] = sec.ToJson();
          RunStageOnSlurm(stage, UnitPlan{name, key.key, ws.Root(), dir, prediction_dir, ctx.work_dir, options}, run.slurm);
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
        fs::remove_all(work_root, ec);
      }
      out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      ws.MarkDone(name, key.key, key.options, key.inputs, ListStageFiles(ws.Root(), name), out.seconds, units);
      out.status = "ran";
    }
    outcomes.push_back(out);
    upstream += "|" + name + ":" + ws.OutputDigest(name);
    if (fs::exists(ws.Dir(name) + "/prediction.json")) prediction_dir = ws.Dir(name);
  }
  // Stages after --until keep their records but will re-check their keys on the next run.
  return outcomes;
}

}  // namespace dage
