#include "stages/core/classical/depth_prior.h"

#include <spdlog/spdlog.h>

#include <cmath>
#include <filesystem>

#include "base/error.h"
#include "export/npy_io.h"

namespace dage {

std::vector<cv::Mat> LoadDepthPriors(const std::string& dir, const std::vector<Frame>& frames) {
  namespace fs = std::filesystem;
  if (!fs::is_directory(dir)) Fail(dir, "depth prior folder not found", "pass a folder with one .npy depth or pointmap per frame");
  std::vector<cv::Mat> out(frames.size());
  int found = 0;
  for (size_t i = 0; i < frames.size(); ++i) {
    const fs::path name(frames[i].name);
    fs::path file = fs::path(dir) / (name.stem().string() + ".npy");
    if (!fs::exists(file)) file = fs::path(dir) / (name.string() + ".npy");
    if (!fs::exists(file)) {
      spdlog::warn("depth prior: no {}.npy in {}; frame '{}' starts from random planes", name.stem().string(), dir, frames[i].name);
      continue;
    }
    cv::Mat m = ReadMatNpy(file.string());
    if (m.channels() == 3) {
      cv::Mat z;
      cv::extractChannel(m, z, 2);
      m = z;
    } else if (m.channels() != 1) {
      Fail(file.string(), "expected an H x W depth or an H x W x 3 pointmap", "write one depth or pointmap per frame");
    }
    m.convertTo(m, CV_32F);
    // Unknown (NaN, infinite, non-positive) depths become 0.
    for (int y = 0; y < m.rows; ++y)
      for (float* p = m.ptr<float>(y), *e = p + m.cols; p != e; ++p)
        if (!std::isfinite(*p) || *p <= 0.f) *p = 0.f;
    out[i] = m;
    ++found;
  }
  if (found == 0) Fail(dir, "no depth prior matches any frame name", "name the files <frame stem>.npy");
  return out;
}

}  // namespace dage
