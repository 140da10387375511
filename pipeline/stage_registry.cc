#include "pipeline/stage_registry.h"

#include "base/error.h"

#include "stages/core/core_stage.h"
#include "stages/eval/eval_stage.h"
#include "stages/export/export_stage.h"
#include "stages/fuse/fuse_stage.h"
#include "stages/ingest/ingest_stage.h"
#include "stages/mesh/mesh_stage.h"
#include "stages/refine/refine_stage.h"

namespace dage {

StageList MakeStages(PipelineOptions& o) {
  StageList s;
  s.push_back(MakeIngestStage(o.ingest));
  s.push_back(MakeCoreStage(o.core));
  s.push_back(MakeRefineStage(o.refine));
  s.push_back(MakeFuseStage(o.fuse));
  s.push_back(MakeMeshStage(o.mesh));
  s.push_back(MakeExportStage(o.exporter));
  s.push_back(MakeEvalStage(o.eval));
  return s;
}

std::vector<std::string> StageNames() {
  PipelineOptions o;
  std::vector<std::string> names;
  for (const auto& s : MakeStages(o)) names.push_back(s->Name());
  return names;
}

void CheckAcrossStages(const PipelineOptions& o) {
  if (!o.core.intrinsics.empty() && o.ingest.PerFrameCamera())
    Fail("--intrinsics", "gives one fixed camera, which conflicts with --camera per-image", "drop one of them");
}

std::vector<OptionSection> AllOptionSections(PipelineOptions& o) {
  std::vector<OptionSection> all;
  for (const auto& s : MakeStages(o))
    for (auto& sec : s->Options()) all.push_back(std::move(sec));
  return all;
}

}  // namespace dage
