// Image sizes and resizes exactly as the official DAGE inference script computes them: the LR
// stream's 252-px rule, the HR token budget rule (Python int() truncation of doubles), and
// OpenCV INTER_LINEAR resizes of the 8-bit RGB frames.
#pragma once
#include <opencv2/core.hpp>

namespace dage::net {

struct StreamSizes {
  int lr_width = 0, lr_height = 0;   // pixels, multiples of the patch size
  int hr_rows = 0, hr_cols = 0;      // HR token grid
  int hr_width() const { return hr_cols * 14; }
  int hr_height() const { return hr_rows * 14; }
};

// LR: the long side capped at min(lr_max (floored to a patch multiple), floor(side/14)*14), the
// short side (long / aspect) floored to a patch multiple. HR: rows = int(sqrt(T / a)),
// cols = int(sqrt(T * a)), a = W / H.
StreamSizes ComputeStreamSizes(int width, int height, int hr_token_budget, int lr_max_size = 252, int patch = 14);

// The model's own recomputation of the HR grid from hr_num_tokens and the HR image's aspect.
void ModelHrGrid(int hr_num_tokens, int img_width, int img_height, int* rows, int* cols);

// cv::resize INTER_LINEAR of an 8-bit RGB image (what the official script feeds the model).
cv::Mat ResizeLinear(const cv::Mat& rgb, int width, int height);

}  // namespace dage::net
