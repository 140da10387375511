// Options of the DAGE network core.
#pragma once
#include <string>

#include "base/options_model.h"

namespace dage {

struct DageCoreOptions {
  std::string weights;
  std::string config;
  std::string section = "full";
  int hr_tokens = 3600;
  std::string device = "cpu";
  template <class V> void Visit(V&& v) {
    DAGE_OPTION(weights, "path", "Checkpoint in safetensors with the official key names (tools/convert_checkpoint.py)");
    DAGE_OPTION(config, "path", "Network configuration JSON (architecture sizes)");
    DAGE_OPTION(section, "", "Which section of the configuration (for example full or tiny)");
    DAGE_OPTION(hr_tokens, "tokens", "High-resolution stream token budget per frame");
    DAGE_OPTION(device, "cpu|cuda", "Device (this build's libtorch is CPU only)");
  }
};

}  // namespace dage
