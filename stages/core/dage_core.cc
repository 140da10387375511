#include "stages/core/dage_core.h"

#include "scene/error.h"

namespace dage {

Prediction RunDageCore(const std::vector<Frame>& frames, const DageCoreOptions& opt, nlohmann::json* report) {
  Fail(opt.weights, "the DAGE network core is not implemented in this build yet (issue 4 is open)", "use --core classical");
}

}  // namespace dage
