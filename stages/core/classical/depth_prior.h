// Depth priors for PatchMatch: one map per frame from any source (a network's depth or pointmap,
// a sensor), in any scale. PatchMatch aligns each map's scale to the sparse points first, then
// starts from it and narrows the depth range around it.
#pragma once
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "scene/frame.h"

namespace dage {

// Reads DIR/<stem>.npy (or DIR/<name>.npy) per frame: an H x W depth, or an H x W x 3 pointmap
// in camera coordinates (its z is used); float32 or float64, 0 or NaN = unknown. Frames without a
// file get an empty map (and a warning). Throws dage::Error naming DIR when no frame has one.
std::vector<cv::Mat> LoadDepthPriors(const std::string& dir, const std::vector<Frame>& frames);

}  // namespace dage
