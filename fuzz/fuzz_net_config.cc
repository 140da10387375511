// Network config reader (JSON in the "dage-golden-config/1" schema, docs/dage.md).
#include "fuzz/fuzz_util.h"
#include "base/error.h"
#include "stages/core/dage/net_config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace dage::fuzz;
  const std::string path = Scratch() + "/config.json";
  WriteBytes(path, data, size);
  for (const char* section : {"tiny", "full"}) {
    try {
      (void)dage::net::LoadNetConfig(path, section);
    } catch (const dage::Error&) {
    }
  }
  return 0;
}
