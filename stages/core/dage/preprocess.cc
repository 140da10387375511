#include "stages/core/dage/preprocess.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "base/error.h"

namespace dage::net {

namespace {
// Python's float // int: floor division.
double FloorDiv(double a, double b) { return std::floor(a / b); }
}  // namespace

StreamSizes ComputeStreamSizes(int W, int H, int T, int lr_max_size, int patch) {
  if (W < patch || H < patch) Fail("image", "is smaller than one " + std::to_string(patch) + "-pixel patch", "use larger images");
  if (T < 1) Fail("--hr-tokens", "must be at least 1", "pass a positive token budget (default 3600)");
  StreamSizes s;
  const double aspect = double(W) / double(H);
  const int max_size = lr_max_size / patch * patch;
  if (W > H) {
    s.lr_width = std::min(max_size, W / patch * patch);
    s.lr_height = int(FloorDiv(double(s.lr_width) / aspect, patch) * patch);
  } else {
    s.lr_height = std::min(max_size, H / patch * patch);
    s.lr_width = int(FloorDiv(double(s.lr_height) * aspect, patch) * patch);
  }
  // x ** 0.5 in Python is libm pow(x, 0.5); use the same function, not sqrt, so edge cases agree.
  s.hr_rows = int(std::pow(double(T) / aspect, 0.5));
  s.hr_cols = int(std::pow(double(T) * aspect, 0.5));
  if (s.lr_width < patch || s.lr_height < patch || s.hr_rows < 1 || s.hr_cols < 1)
    Fail("image", "aspect ratio " + std::to_string(aspect) + " is too extreme for the network's patch grids", "crop the images closer to 4:3");
  return s;
}

void ModelHrGrid(int hr_num_tokens, int img_width, int img_height, int* rows, int* cols) {
  const double aspect = double(img_width) / double(img_height);
  *rows = int(std::pow(double(hr_num_tokens) / aspect, 0.5));
  *cols = int(std::pow(double(hr_num_tokens) * aspect, 0.5));
}

cv::Mat ResizeLinear(const cv::Mat& rgb, int width, int height) {
  cv::Mat out;
  cv::resize(rgb, out, cv::Size(width, height), 0, 0, cv::INTER_LINEAR);
  return out;
}

}  // namespace dage::net
