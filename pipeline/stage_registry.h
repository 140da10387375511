// The stages in data-flow order. A new stage is one folder under stages/ plus one line in
// stage_registry.cc.
#pragma once
#include <string>
#include <vector>

#include "base/stage.h"
#include "pipeline/pipeline_options.h"

namespace dage {

// The stages, each bound to its options inside o (o must outlive them).
StageList MakeStages(PipelineOptions& o);
std::vector<std::string> StageNames();
// Checks options of different stages that contradict each other (one stage's Check() sees only
// its own); throws dage::Error naming both options.
void CheckAcrossStages(const PipelineOptions& o);
// Every option section of every stage, in stage order: the CLI, the config file and
// `dage options` are made from this list.
std::vector<OptionSection> AllOptionSections(PipelineOptions& o);

}  // namespace dage
