#include "stages/core/dage_core.h"

#include <spdlog/spdlog.h>

#include <cmath>
#include <optional>

#include "base/progress.h"
#include "base/error.h"
#include "base/threads.h"
#include "stages/core/dage/net_runner.h"

namespace dage {

Prediction RunDageCore(const std::vector<Frame>& frames, const DageCoreOptions& opt, const Intrinsics* known_intrinsics, nlohmann::json* report) {
  if (opt.weights.empty())
    Fail("--weights", "the DAGE core needs the official checkpoint", "pass --weights model.safetensors (tools/convert_checkpoint.py converts the .pt), or use --core classical");
  if (opt.config.empty()) Fail("--config", "the DAGE core needs the network config", "pass --config with the network configuration JSON (its schema: docs/dage.md)");
  if (frames.empty()) Fail("input", "no frames", "give at least one image");
  std::vector<cv::Mat> images;
  std::vector<std::string> names;
  for (const auto& f : frames) {
    if (f.image.size() != frames[0].image.size())
      Fail(f.name, "has a different size from the first frame (" + std::to_string(frames[0].width) + "x" + std::to_string(frames[0].height) + ")",
           "the DAGE network takes frames of one size: resize them, or use --core classical (one camera per image size)");
    images.push_back(f.image);
    names.push_back(f.name);
  }
  net::NetRunOptions nopt;
  nopt.threads = WorkerThreads();
  std::optional<Intrinsics> known;
  if (known_intrinsics) {
    known = known_intrinsics->At(frames[0].width, frames[0].height);
    if (known->HasDistortion())
      Fail("--intrinsics", "has lens distortion, which the DAGE network does not model", "undistort the images first (colmap image_undistorter) or use --core classical");
    nopt.known_fx_px = 0.5 * (known->fx + known->fy);
  }
  nopt.config = opt.config;
  nopt.section = opt.section;
  nopt.weights = opt.weights;
  nopt.hr_tokens = opt.hr_tokens;
  nopt.device = opt.device;
  Progress progress("dage network", int(frames.size()));
  const auto r = net::RunDageNetwork(images, nopt, "", names, [&](int done, int) {
    Progress::ThrowIfInterrupted("the DAGE network");
    progress.Tick();
  });

  progress.Done();
  Prediction pred;
  pred.core = "dage";
  pred.metric_scale = 1.0;  // pointmaps and translations are already metric
  pred.scale_is_metric = true;
  for (size_t i = 0; i < frames.size(); ++i) {
    const auto& nf = r.frames[i];
    FramePrediction fp;
    fp.name = frames[i].name;
    fp.registered = true;
    fp.original_width = frames[i].width;
    fp.original_height = frames[i].height;
    fp.points = nf.points.clone();
    fp.confidence = cv::Mat(nf.points.size(), CV_32F, 0.0f);
    // Confidence: sigmoid of the logit (same order as the logits, positive) where the official mask
    // keeps the pixel; masked pixels get NaN points and confidence 0, as the contract asks.
    for (int y = 0; y < fp.points.rows; ++y)
      for (int x = 0; x < fp.points.cols; ++x) {
        if (nf.mask.at<uint8_t>(y, x)) {
          fp.confidence.at<float>(y, x) = float(1.0 / (1.0 + std::exp(-double(nf.conf_logits.at<float>(y, x)))));
        } else {
          fp.points.at<cv::Vec3f>(y, x) = cv::Vec3f(NAN, NAN, NAN);
        }
      }
    fp.intrinsics.width = fp.points.cols;
    fp.intrinsics.height = fp.points.rows;
    fp.intrinsics.fx = nf.fx, fp.intrinsics.fy = nf.fy, fp.intrinsics.cx = nf.cx, fp.intrinsics.cy = nf.cy;
    // Given intrinsics are what the cameras are: exported as given (at the pointmap's size).
    if (known) fp.intrinsics = known->Rescaled(fp.points.cols, fp.points.rows);
    Eigen::Matrix4d T;
    for (int k = 0; k < 16; ++k) T(k / 4, k % 4) = nf.pose[k];
    fp.pose = Pose::FromMatrix(T);
    pred.frames.push_back(std::move(fp));
  }
  if (report)
    *report = {{"core", "dage"},           {"metric_scale", r.metric_scale}, {"lr_size", {r.lr_width, r.lr_height}},
               {"hr_size", {r.hr_width, r.hr_height}}, {"hr_tokens", opt.hr_tokens}, {"seconds_lr_stream", r.seconds_lr},
               {"seconds_hr_stream", r.seconds_hr},    {"seconds_heads", r.seconds_heads}, {"registered", frames.size()},
               {"intrinsics_given", bool(known)}};
  return pred;
}

}  // namespace dage
