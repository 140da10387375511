#include "stages/core/dage_net_command.h"

#include <CLI/CLI.hpp>

#include "scene/error.h"

namespace dage {

void AddDageNetOptions(CLI::App* c, DageNetFlags& f) {
  c->add_option("--config", f.config, "Configuration JSON")->required();
  c->add_option("--section", f.section, "Configuration section (tiny | full)");
  c->add_option("--weights", f.weights, "Weights (.safetensors, official key names)")->required();
  c->add_option("--hr-tokens", f.hr_tokens, "High-resolution token budget");
  c->add_option("--images", f.images, "Input images, in order")->required();
  c->add_option("--dump", f.dump, "Output .safetensors with every named intermediate")->required();
  c->add_option("--device", f.device, "cpu | cuda");
}

int RunDageNet(const DageNetFlags& f) {
  Fail(f.weights, "the DAGE network is not implemented in this build yet (issue 4 is open)", "use --core classical");
}

}  // namespace dage
