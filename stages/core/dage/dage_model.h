// The DAGE network: LR Pi3 stream (poses), HR MoGe-2 stream (per frame, native resolution),
// cross-attention adapter, MoGe-2 conv heads (pointmaps, confidence) and the metric-scale head,
// plus the official post-processing (metric scaling, mask, focal/shift recovery, world points).
// Every named intermediate of shared/dage/README.md can be recorded into a TensorDump.
#pragma once
#include <ATen/ATen.h>

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "stages/core/dage/adapter.h"
#include "stages/core/dage/camera_head.h"
#include "stages/core/dage/cls_decoder.h"
#include "stages/core/dage/conv_stack.h"
#include "stages/core/dage/net_config.h"
#include "stages/core/dage/params.h"
#include "stages/core/dage/pi3_decoder.h"
#include "stages/core/dage/vit_encoder.h"

namespace dage::net {

// Named tensors recorded during a forward pass (names, layouts and sampling as the golden files).
struct TensorDump {
  std::map<std::string, at::Tensor> tensors;
  void Put(const std::string& name, const at::Tensor& t) { tensors[name] = t.detach().contiguous(); }
};

// Rows 0, S, 2S, ... and always the last row (the golden files' `_sS` convention), on two dims.
at::Tensor SampleGrid(const at::Tensor& t, int64_t dim_h, int64_t dim_w, int64_t S);

struct DageOutputs {
  at::Tensor local_points;   // (N, H, W, 3) camera coordinates, metric
  at::Tensor conf_logits;    // (N, H, W)
  at::Tensor mask;           // (N, H, W) bool: sigmoid(logit) > threshold
  at::Tensor poses;          // (N, 4, 4) camera-to-world, translation metric
  at::Tensor focal, shift;   // (N)
  at::Tensor intrinsics;     // (N, 3, 3) normalised (row 0 times W, row 1 times H for pixels)
  double metric_scale = 1.0;
};

struct StageTimes {
  double lr_stream = 0, hr_stream = 0, heads = 0, metric = 0, post = 0;  // seconds
};

struct RunOptions {
  bool skip_adapter = false;  // the HR-only path: fused tokens = HR tokens (for tests and ablation)
  // > 0: the focal is known (relative to half the image diagonal, as get_intrinsics' fov_x branch
  // computes it) and only the shift is solved; else focal and shift are recovered.
  double known_focal = 0;
};

class DageModel {
 public:
  DageModel(const NetConfig& cfg, std::unique_ptr<ParamStore> params);

  // lr_u8 (N, h, w, 3) and hr_u8 (N, Hi, Wi, 3) uint8 RGB frames already at the stream sizes;
  // hr_num_tokens as the inference script hands it to the model. `on_frame(done, total)` is called
  // after each frame's HR stream.
  DageOutputs Run(const at::Tensor& lr_u8, const at::Tensor& hr_u8, int hr_num_tokens, TensorDump* dump = nullptr,
                  const std::function<void(int, int)>& on_frame = {}, StageTimes* times = nullptr,
                  const RunOptions& run = RunOptions()) const;

  const NetConfig& config() const { return cfg_; }
  const ParamStore& params() const { return *params_; }
  Adapter& adapter() { return *adapter_; }

 private:
  NetConfig cfg_;
  std::unique_ptr<ParamStore> params_;
  Rope2D rope_;
  at::Tensor image_mean_, image_std_, hr_image_mean_, hr_image_std_;
  std::unique_ptr<VitEncoder> encoder_, hr_encoder_;
  std::vector<Conv> hr_projections_;
  std::unique_ptr<Pi3Decoder> decoder_;
  std::unique_ptr<FrameDecoder> camera_decoder_;
  std::unique_ptr<CameraHead> camera_head_;
  std::unique_ptr<Adapter> adapter_;
  std::unique_ptr<ConvStack> neck_, points_head_, mask_head_;
  std::unique_ptr<MetricScaleHead> metric_;
};

// MoGe's normalized_view_plane_uv: (H, W, 2) float32.
at::Tensor NormalizedViewPlaneUv(int64_t width, int64_t height, double aspect);

}  // namespace dage::net
