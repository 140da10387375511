// The output contract of every core: per-frame local pointmaps, confidence, intrinsics, pose,
// and one scene scale.
#pragma once
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "scene/camera.h"
#include "scene/pose.h"
#include "scene/sparse_model.h"

namespace dage {

struct FramePrediction {
  std::string name;
  bool registered = false;   // false: the core could not place this frame; pose and maps are empty
  cv::Mat points;            // CV_32FC3, H x W, camera coordinates; NaN where invalid
  cv::Mat confidence;        // CV_32F, H x W, larger is better; 0 where invalid
  Intrinsics intrinsics;     // at the pointmap resolution
  Pose pose;                 // camera-to-world, OpenCV axes
  int original_width = 0, original_height = 0;
  std::string points_path, confidence_path;  // where the maps were read from ("" when computed)
};

struct Prediction {
  std::string core;                  // "classical" or "dage"
  std::vector<FramePrediction> frames;
  double metric_scale = 1.0;         // multiply pointmaps and translations by this for metres
  bool scale_is_metric = false;      // true when the scale is metric (DAGE head, or known intrinsics + GT)
  SparseModel sparse;                // multi-view tracks when the core has them (classical)

  int NumRegistered() const {
    int n = 0;
    for (const auto& f : frames) n += f.registered;
    return n;
  }
};

}  // namespace dage
