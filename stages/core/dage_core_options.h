// Options of the DAGE network core.
#pragma once
#include <string>

namespace dage {

struct DageCoreOptions {
  std::string weights;          // safetensors checkpoint (official key names)
  std::string config;           // JSON config in the schema of shared/dage/tiny-config.json
  std::string section = "full"; // which section of the config (tiny | full)
  int hr_tokens = 3600;         // HR token budget
  std::string device = "cpu";   // cpu | cuda
};

}  // namespace dage
