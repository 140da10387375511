// safetensors header and layout validation (checkpoints, golden dumps), in memory.
#include "fuzz/fuzz_util.h"
#include "base/error.h"
#include "export/safetensors.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    auto f = dage::net::SafetensorsFile::FromBuffer(data, size, "fuzz.safetensors");
    // Touch every validated byte range: a range the validation let through must be readable.
    volatile uint8_t sink = 0;
    for (const auto& [name, v] : f->tensors())
      if (v.nbytes) sink = sink ^ v.data[0] ^ v.data[v.nbytes - 1];
  } catch (const dage::Error&) {
  }
  return 0;
}
