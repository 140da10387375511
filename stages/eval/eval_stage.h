// The eval stage as a pipeline object (see base/stage.h).
#pragma once
#include <memory>

#include "base/stage.h"
#include "stages/eval/eval_options.h"

namespace dage {
std::unique_ptr<Stage> MakeEvalStage(EvalOptions& options);
}  // namespace dage
