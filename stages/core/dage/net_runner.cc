#include "stages/core/dage/net_runner.h"

#include <mutex>

#include <ATen/ATen.h>
#include <ATen/Parallel.h>

#include <nlohmann/json.hpp>

#include "base/error.h"
#include "base/threads.h"
#include "stages/core/dage/dage_model.h"
#include "stages/core/dage/focal_shift.h"
#include "stages/core/dage/reusing_allocator.h"
#include "stages/core/dage/preprocess.h"

namespace dage::net {
namespace {

at::Tensor StackU8(const std::vector<cv::Mat>& frames) {
  const int H = frames[0].rows, W = frames[0].cols;
  at::Tensor t = at::empty({int64_t(frames.size()), H, W, 3}, at::kByte);
  for (size_t i = 0; i < frames.size(); ++i) {
    cv::Mat c = frames[i].isContinuous() ? frames[i] : frames[i].clone();
    std::memcpy(t[i].data_ptr<uint8_t>(), c.data, size_t(H) * W * 3);
  }
  return t;
}

DType ToDType(at::ScalarType s) {
  switch (s) {
    case at::kFloat: return DType::kF32;
    case at::kLong: return DType::kI64;
    case at::kByte: return DType::kU8;
    case at::kBool: return DType::kBool;
    default: throw std::runtime_error("unsupported dump dtype");
  }
}

}  // namespace

NetRunResult RunDageNetwork(const std::vector<cv::Mat>& frames, const NetRunOptions& opt, const std::string& dump_path,
                            const std::vector<std::string>& names, const std::function<void(int, int)>& on_frame) {
  if (opt.device != "cpu") {
    if (opt.device == "cuda" && !at::hasCUDA())
      Fail("--device cuda", "this build's libtorch has no CUDA support (Debian's libtorch is CPU-only)",
           "run with --device cpu, or rebuild against a CUDA build of libtorch");
    if (opt.device != "cuda") Fail("--device " + opt.device, "is not a known device", "use cpu or cuda");
    Fail("--device cuda", "running the network on CUDA is not wired in this build", "use --device cpu");
  }
  if (frames.empty()) Fail("images", "no frames given to the DAGE network", "pass at least one image");
  for (size_t i = 0; i < frames.size(); ++i) {
    if (frames[i].type() != CV_8UC3) Fail(names.size() > i ? names[i] : "frame " + std::to_string(i), "is not an 8-bit RGB image", "convert it");
    if (frames[i].size() != frames[0].size())
      Fail(names.size() > i ? names[i] : "frame " + std::to_string(i), "has a different size from the first frame",
           "the network takes frames of one size: resize or split the input");
  }
  {
    // libtorch's own default comes from its CPU detection, which gives 1 thread on CPUs it does not
    // know (Debian's 1.13 on AMD family 1Ah, for one): the network then ran on one core of many.
    const int threads = opt.threads > 0 ? opt.threads : UsableCpuCount();
    // The inter-op pool can be sized once per process, before its first use.
    static std::once_flag interop_once;
    std::call_once(interop_once, [&] { at::set_num_interop_threads(threads); });
    at::set_num_threads(threads);
  }
  const NetConfig cfg = LoadNetConfig(opt.config, opt.section);
  DageModel model(cfg, ParamStore::FromCheckpoint(opt.weights));
  // Activations reuse mapped memory from block to block and frame to frame (no page faults).
  ScopedReusingAllocator reuse;

  const int W = frames[0].cols, H = frames[0].rows;
  const StreamSizes sz = ComputeStreamSizes(W, H, opt.hr_tokens, cfg.lr_max_size, cfg.patch_size);
  std::vector<cv::Mat> lr, hr;
  for (const auto& f : frames) {
    lr.push_back(ResizeLinear(f, sz.lr_width, sz.lr_height));
    hr.push_back(ResizeLinear(f, sz.hr_cols * cfg.patch_size, sz.hr_rows * cfg.patch_size));
  }
  const at::Tensor lr_u8 = StackU8(lr), hr_u8 = StackU8(hr);
  TensorDump dump;
  StageTimes times;
  RunOptions run;
  if (opt.known_fx_px > 0) run.known_focal = RelativeFocal(opt.known_fx_px, W, H);
  const DageOutputs out = model.Run(lr_u8, hr_u8, sz.hr_rows * sz.hr_cols, dump_path.empty() ? nullptr : &dump, on_frame, &times, run);

  NetRunResult r;
  r.metric_scale = out.metric_scale;
  r.lr_width = sz.lr_width, r.lr_height = sz.lr_height;
  r.hr_width = int(hr_u8.size(2)), r.hr_height = int(hr_u8.size(1));
  r.seconds_lr = times.lr_stream, r.seconds_hr = times.hr_stream, r.seconds_heads = times.heads;
  r.seconds_metric = times.metric, r.seconds_post = times.post;
  const int Hi = r.hr_height, Wi = r.hr_width;
  for (int64_t f = 0; f < out.local_points.size(0); ++f) {
    NetFrameResult fr;
    fr.points = cv::Mat(Hi, Wi, CV_32FC3);
    std::memcpy(fr.points.data, out.local_points[f].contiguous().data_ptr<float>(), size_t(Hi) * Wi * 3 * 4);
    fr.conf_logits = cv::Mat(Hi, Wi, CV_32F);
    std::memcpy(fr.conf_logits.data, out.conf_logits[f].contiguous().data_ptr<float>(), size_t(Hi) * Wi * 4);
    fr.mask = cv::Mat(Hi, Wi, CV_8U);
    const at::Tensor m = out.mask[f].to(at::kByte).mul(255).contiguous();
    std::memcpy(fr.mask.data, m.data_ptr<uint8_t>(), size_t(Hi) * Wi);
    const at::Tensor P = out.poses[f].to(at::kDouble).contiguous();
    for (int k = 0; k < 16; ++k) fr.pose[k] = P.data_ptr<double>()[k];
    const at::Tensor K = out.intrinsics[f].to(at::kDouble);
    fr.fx = K[0][0].item<double>() * Wi, fr.fy = K[1][1].item<double>() * Hi;
    fr.cx = K[0][2].item<double>() * Wi, fr.cy = K[1][2].item<double>() * Hi;
    fr.focal = out.focal[f].item<double>(), fr.shift = out.shift[f].item<double>();
    r.frames.push_back(fr);
  }

  if (!dump_path.empty()) {
    dump.Put("input.raw_u8", StackU8(frames));
    dump.Put("input.lr_u8", lr_u8);
    dump.Put("input.hr_u8", hr_u8);
    SafetensorsWriter wr;
    for (const auto& [name, t] : dump.tensors) {
      const at::Tensor c = t.contiguous();
      wr.Add(name, ToDType(c.scalar_type()), c.sizes().vec(), c.data_ptr(), size_t(c.numel()) * c.element_size());
    }
    wr.SetMetadata("images", nlohmann::json(names).dump());
    wr.SetMetadata("hr_token_budget", std::to_string(opt.hr_tokens));
    wr.SetMetadata("hr_num_tokens", std::to_string(sz.hr_rows * sz.hr_cols));
    wr.SetMetadata("lr_hw", nlohmann::json({sz.lr_height, sz.lr_width}).dump());
    wr.SetMetadata("hr_hw", nlohmann::json({Hi, Wi}).dump());
    wr.SetMetadata("lr_tokens_hw", nlohmann::json({sz.lr_height / cfg.patch_size, sz.lr_width / cfg.patch_size}).dump());
    wr.SetMetadata("hr_tokens_hw", nlohmann::json({sz.hr_rows, sz.hr_cols}).dump());
    wr.SetMetadata("sample_rule", "suffix _sS: rows/cols 0,S,2S,... plus the last index");
    wr.SetMetadata("weights", opt.weights);
    wr.Write(dump_path);
  }
  return r;
}

}  // namespace dage::net
