// NumPy .npy (format 1.0) arrays, little-endian, C order: the on-disk format of per-frame maps,
// readable with numpy.load. Written here because the format is a 10-line header plus raw data.
#pragma once
#include <opencv2/core.hpp>
#include <cstdint>
#include <string>
#include <vector>

namespace dage {

struct NpyArray {
  std::string dtype;            // "<f4", "<f8", "<i4", "<i8", "|u1"
  std::vector<int64_t> shape;
  std::vector<char> data;       // raw bytes
  size_t NumElements() const;
  size_t ItemSize() const;
};

void WriteNpy(const std::string& path, const NpyArray& a);  // atomic
NpyArray ReadNpy(const std::string& path);                  // validates header and size
// The same from bytes in memory (an .npz member); errors name `what`.
NpyArray ParseNpy(const std::string& bytes, const std::string& what);

// cv::Mat <-> npy: an H x W x C Mat becomes shape (H, W, C) (or (H, W) when C == 1).
void WriteMatNpy(const std::string& path, const cv::Mat& m);
cv::Mat ReadMatNpy(const std::string& path);

}  // namespace dage
