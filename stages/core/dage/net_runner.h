// Runs the DAGE network on 8-bit RGB frames with the official preprocessing: builds the model
// from a config + checkpoint, resizes every frame to the LR and HR stream sizes, runs, and hands
// back the outputs (and, on request, every named intermediate plus the input tensors).
#pragma once
#include <opencv2/core.hpp>

#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace dage::net {

struct NetRunOptions {
  std::string config, section = "full", weights;
  int hr_tokens = 3600;      // HR token budget
  std::string device = "cpu";
  int threads = 0;           // 0 = every CPU the process may run on (not libtorch's default: see net_runner.cc)
  double known_fx_px = 0;    // > 0: the focal in pixels of the input frames; only the shift is solved
};

struct NetFrameResult {
  cv::Mat points;            // CV_32FC3 at the HR image size, camera coordinates, metric
  cv::Mat conf_logits;       // CV_32F
  cv::Mat mask;              // CV_8U, 255 where sigmoid(logit) > threshold
  double pose[16];           // camera-to-world, row-major, translation metric
  double fx, fy, cx, cy;     // pixels of the HR image
  double focal, shift;
};

struct NetRunResult {
  std::vector<NetFrameResult> frames;
  double metric_scale = 1;
  int lr_width = 0, lr_height = 0, hr_width = 0, hr_height = 0;
  double seconds_lr = 0, seconds_hr = 0, seconds_heads = 0, seconds_metric = 0, seconds_post = 0;
};

// Frames must share one size. `dump_path` non-empty: writes the golden-format intermediates.
NetRunResult RunDageNetwork(const std::vector<cv::Mat>& rgb_frames, const NetRunOptions& opt, const std::string& dump_path = "",
                            const std::vector<std::string>& image_names = {}, const std::function<void(int, int)>& on_frame = {});

}  // namespace dage::net
