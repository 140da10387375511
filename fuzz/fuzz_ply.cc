// PLY reader (ASCII and binary; clouds and meshes).
#include "fuzz/fuzz_util.h"
#include "base/error.h"
#include "export/ply_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace dage::fuzz;
  const std::string path = Scratch() + "/in.ply";
  WriteBytes(path, data, size);
  try {
    (void)dage::ReadPlyCloud(path);
  } catch (const dage::Error&) {
  }
  try {
    (void)dage::ReadPlyMesh(path);
  } catch (const dage::Error&) {
  }
  return 0;
}
