// Built when DAGE_WITH_TORCH is OFF: `dage net` explains how to get it.
#include <CLI/CLI.hpp>

#include "base/error.h"
#include "pipeline/net_command.h"

namespace dage {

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
