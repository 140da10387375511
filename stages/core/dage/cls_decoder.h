// Metric-scale decoder: each frame's HR class token attends to that frame's fused tokens
// (cross-only block), then the class tokens attend to each other across frames (qk-norm,
// LayerScale, no RoPE), depth times; linear_out + class token, mean over frames, MLP, exp.
#pragma once
#include <ATen/ATen.h>

#include <vector>

#include "stages/core/dage/layers.h"
#include "stages/core/dage/net_config.h"

namespace dage::net {

struct MetricScaleOutput {
  at::Tensor cls_decoder_out;  // (N, 1, C)
  at::Tensor pooled_cls;       // (1, C)
  at::Tensor log_scale;        // (1, 1)
  at::Tensor scale;            // (1, 1)
};

class MetricScaleHead {
 public:
  MetricScaleHead(ParamStore& p, const NetConfig& c);
  // Projects one frame's fused tokens (1, HW, C) into the decoder's context (kept per frame, so the
  // HR stream can run one frame at a time).
  at::Tensor ProjectContext(const at::Tensor& fused_frame) const { return projects_y_(fused_frame); }
  // cls (N, C): HR class tokens; contexts: the projected fused tokens of each frame.
  MetricScaleOutput operator()(const at::Tensor& cls, const std::vector<at::Tensor>& contexts) const;

 private:
  Linear projects_x_, projects_y_, linear_out_;
  std::vector<CrossOnlyBlock> cross_;
  std::vector<SelfBlock> self_;
  std::vector<Linear> mlp_;
};

}  // namespace dage::net
