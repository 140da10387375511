// Workspace manifest reader (manifest.json of a workspace folder).
#include "fuzz/fuzz_util.h"
#include "pipeline/workspace.h"
#include "base/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace dage::fuzz;
  const std::string root = Scratch() + "/ws";
  std::filesystem::create_directories(root);
  WriteBytes(root + "/manifest.json", data, size);
  try {
    dage::Workspace ws(root);
    for (const char* s : {"ingest", "core", "fuse"}) {
      (void)ws.IsUpToDate(s, "0123");
      (void)ws.OutputDigest(s);
      (void)ws.Status(s);
    }
  } catch (const dage::Error&) {
  }
  return 0;
}
