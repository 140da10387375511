// The `dage demo` and `dage synth` commands.
#pragma once
#include <string>

#include "datasets/synthetic_scene.h"
#include "pipeline/pipeline_options.h"

namespace dage {

// Generates the synthetic scene (unless already there), reconstructs it with the classical
// core, exports, evaluates and prints a summary. Returns the process exit code.
int RunDemo(const std::string& workspace, PipelineOptions base, const RunOptions& run);
void RunSynth(const std::string& out_dir, const SyntheticOptions& opt);
// One-paragraph summary of a finished workspace (registered frames, errors, output paths).
std::string SummariseWorkspace(const std::string& workspace);
// dage eval --cloud FILE --gt-scan SCAN -o DIR: scores a cloud or mesh file, prints the scores.
int RunEvalCloud(const std::string& cloud, const EvalOptions& opt, const std::string& out_dir);

}  // namespace dage
