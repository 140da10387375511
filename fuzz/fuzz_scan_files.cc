// The files a scan comparison reads: the scan (STL, or PLY with faces sampled by area), a
// Tanks-and-Temples crop volume (JSON) and a 4x4 transform (text). The first byte picks which.
#include "base/error.h"
#include "fuzz/fuzz_util.h"
#include "stages/eval/scan_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace dage::fuzz;
  if (size < 1) return 0;
  const int kind = data[0] % 4;
  static const char* names[] = {"/s.stl", "/s.ply", "/crop.json", "/t.txt"};
  const std::string path = Scratch() + names[kind];
  WriteBytes(path, data + 1, size - 1);
  try {
    switch (kind) {
      case 0:
      case 1: {
        const dage::PointCloud c = dage::LoadScanPoints(path, 64);
        dage::CropVolume v;
        v.polygon = {{0, 0}, {1, 0}, {0, 1}};
        v.axis_max = 1;
        (void)dage::Crop(c, v);
        break;
      }
      case 2: {
        const dage::CropVolume v = dage::ReadCropVolume(path);
        (void)v.Contains(Eigen::Vector3f(0.5f, 0.5f, 0.5f));
        break;
      }
      case 3:
        (void)dage::ReadTransformFile(path);
        break;
    }
  } catch (const dage::Error&) {
  }
  return 0;
}
