// The cross-attention adapter (ContextTransformerDecoder): HR tokens attend to the LR decoder
// tokens (RoPE with each HR token at its nearest LR cell), then to each other (interpolated
// RoPE on the HR grid); fused = hr_tokens + adapter output.
#pragma once
#include <ATen/ATen.h>

#include <vector>

#include "stages/core/dage/layers.h"
#include "stages/core/dage/net_config.h"

namespace dage::net {

struct AdapterPositions {
  at::Tensor cross_q, cross_k, self;  // (HW, 2), (R + hw, 2), (HW, 2), int64
};

// Positions for an HR grid (H, W) over an LR grid (h, w) with R registers.
AdapterPositions MakeAdapterPositions(int64_t H, int64_t W, int64_t h, int64_t w, int64_t registers);

class Adapter {
 public:
  Adapter(ParamStore& p, const AdapterConfig& c, double rope_base);
  // hr (N, HW, C_hr), ctx (N, R + hw, C_lr) -> adapter output (N, HW, out_dim), before the residual.
  at::Tensor operator()(const at::Tensor& hr, const at::Tensor& ctx, const AdapterPositions& pos) const;
  // Replaces the output projection with zeros (the HR-only path; used by tests).
  void ZeroOutputProjection();

 private:
  Rope2D rope_, rope_interp_;
  Linear projects_x_, projects_y_, linear_out_;
  std::vector<CrossBlock> blocks_;
};

}  // namespace dage::net
