// COLMAP binary model reader: cameras.bin, images.bin, points3D.bin (parts split by "\n====\n").
#include "export/colmap_model.h"
#include "fuzz/fuzz_util.h"
#include "base/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace dage::fuzz;
  const std::string dir = Scratch() + "/model";
  std::filesystem::create_directories(dir);
  const auto parts = SplitParts(data, size, 3);
  WriteText(dir + "/cameras.bin", parts[0]);
  WriteText(dir + "/images.bin", parts[1]);
  WriteText(dir + "/points3D.bin", parts[2]);
  try {
    const dage::ColmapModel m = dage::ReadColmapBinary(dir);
    dage::ValidateColmapModel(m, dir);
    (void)dage::ColmapMeanReprojectionError(m);
  } catch (const dage::Error&) {
  }
  return 0;
}
