#include "pipeline/net_command.h"

#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>

#include "base/error.h"
#include "base/threads.h"
#include "stages/core/dage/net_runner.h"

namespace dage {

void AddDageNetOptions(CLI::App* c, DageNetFlags& f) {
  c->add_option("--config", f.config, "Network configuration JSON (schema: docs/dage.md)")->required();
  c->add_option("--section", f.section, "Configuration section (tiny | full)");
  c->add_option("--weights", f.weights, "Weights (.safetensors, official key names)")->required();
  c->add_option("--hr-tokens", f.hr_tokens, "High-resolution token budget (default 3600)");
  c->add_option("--images", f.images, "Input images, in order")->required();
  c->add_option("--dump", f.dump, "Output .safetensors with every named intermediate")->required();
  c->add_option("--device", f.device, "cpu | cuda");
}

int RunDageNet(const DageNetFlags& f) {
  std::vector<cv::Mat> frames;
  for (const auto& path : f.images) {
    // As the official inference script: OpenCV decode, BGR -> RGB.
    cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR);
    if (bgr.empty()) Fail(path, "cannot be read as an image (missing, truncated or not an image)", "check the file");
    cv::Mat rgb;
    cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
    frames.push_back(rgb);
  }
  net::NetRunOptions opt;
  opt.config = f.config;
  opt.section = f.section;
  opt.weights = f.weights;
  opt.hr_tokens = f.hr_tokens;
  opt.device = f.device;
  opt.threads = WorkerThreads();
  const auto r = net::RunDageNetwork(frames, opt, f.dump, f.images, [](int done, int total) { spdlog::info("net: frame {}/{}", done, total); });
  std::printf("dage net: %zu frames, LR %dx%d, HR %dx%d, metric scale %.6g; wrote %s\n", r.frames.size(), r.lr_width, r.lr_height,
              r.hr_width, r.hr_height, r.metric_scale, f.dump.c_str());
  return 0;
}

}  // namespace dage
