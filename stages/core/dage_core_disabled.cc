// Built when DAGE_WITH_TORCH is OFF: the DAGE core and `dage net` explain how to get them.
#include <CLI/CLI.hpp>

#include "scene/error.h"
#include "stages/core/dage_core.h"
#include "stages/core/dage_net_command.h"

namespace dage {

Prediction RunDageCore(const std::vector<Frame>&, const DageCoreOptions&, nlohmann::json*) {
  Fail("--core dage", "this build has no DAGE network (configured with -DDAGE_WITH_TORCH=OFF)", "reconfigure with libtorch, or use --core classical");
}

void AddDageNetOptions(CLI::App* c, DageNetFlags& f) {
  c->add_option("--config", f.config);
  c->add_option("--section", f.section);
  c->add_option("--weights", f.weights);
  c->add_option("--hr-tokens", f.hr_tokens);
  c->add_option("--images", f.images);
  c->add_option("--dump", f.dump);
  c->add_option("--device", f.device);
}

int RunDageNet(const DageNetFlags&) {
  Fail("dage net", "this build has no DAGE network (configured with -DDAGE_WITH_TORCH=OFF)", "reconfigure with libtorch");
}

}  // namespace dage
