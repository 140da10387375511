// COLMAP dense workspace: images/, sparse/, stereo/{depth_maps,normal_maps}/NAME.geometric.bin
// (COLMAP's array format), stereo/patch-match.cfg and stereo/fusion.cfg.
#pragma once
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "export/colmap_model.h"
#include "scene/frame.h"
#include "scene/prediction.h"

namespace dage {

// COLMAP array file: ASCII "W&H&C&" then float32 planar data (channel by channel, row-major).
void WriteColmapArray(const std::string& path, const cv::Mat& m);
cv::Mat ReadColmapArray(const std::string& path);

void WriteDenseWorkspace(const std::string& dir, const std::vector<Frame>& frames, const Prediction& pred, const ColmapModel& model);

}  // namespace dage
