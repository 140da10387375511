// Built when DAGE_WITH_TORCH is OFF: the DAGE core explains how to get it.
#include "base/error.h"
#include "stages/core/dage_core.h"

namespace dage {

Prediction RunDageCore(const std::vector<Frame>&, const DageCoreOptions&, const Intrinsics*, nlohmann::json*) {
  Fail("--core dage", "this build has no DAGE network (configured with -DDAGE_WITH_TORCH=OFF)", "reconfigure with libtorch, or use --core classical");
}

}  // namespace dage
