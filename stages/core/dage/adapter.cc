#include "stages/core/dage/adapter.h"

namespace dage::net {

AdapterPositions MakeAdapterPositions(int64_t H, int64_t W, int64_t h, int64_t w, int64_t registers) {
  const auto opt = at::TensorOptions().dtype(at::kLong);
  AdapterPositions p;
  const at::Tensor lr = at::cartesian_prod({at::arange(h, opt), at::arange(w, opt)});  // (hw, 2)
  const at::Tensor hr = at::cartesian_prod({at::arange(H, opt), at::arange(W, opt)});
  // Nearest LR cell of each HR token: nearest-resize the LR position grid to the HR grid.
  const at::Tensor lr_map = lr.view({1, h, w, 2}).permute({0, 3, 1, 2}).to(at::kFloat);
  const at::Tensor near = at::upsample_nearest2d(lr_map, {H, W}, c10::nullopt, c10::nullopt);
  p.cross_q = near.permute({0, 2, 3, 1}).reshape({H * W, 2}).to(at::kLong) + 1;
  p.cross_k = at::cat({at::zeros({registers, 2}, opt), lr + 1}, 0);
  p.self = hr + 1;
  return p;
}

Adapter::Adapter(ParamStore& p, const AdapterConfig& c, double rope_base)
    : projects_x_(p, "adapter.projects_x.", c.hidden_in_dim, c.embed_dim),
      projects_y_(p, "adapter.projects_y.", c.context_in_dim, c.embed_dim) {
  rope_.base = rope_base;
  rope_interp_.base = rope_base;
  rope_interp_.interpolated_max_len = c.rope_max_len;
  BlockOptions o;
  o.dim = c.embed_dim;
  o.heads = c.num_heads;
  o.mlp_ratio = c.mlp_ratio;
  o.ln_eps = c.ln_eps;
  o.rope = &rope_;
  for (int i = 0; i < c.depth; ++i) blocks_.emplace_back(p, "adapter.blocks." + std::to_string(i) + ".", o, &rope_interp_, c.cross_first);
  linear_out_ = Linear(p, "adapter.linear_out.", c.embed_dim, c.out_dim);
}

at::Tensor Adapter::operator()(const at::Tensor& hr, const at::Tensor& ctx, const AdapterPositions& pos) const {
  const int64_t N = hr.size(0);
  at::Tensor x = projects_x_(hr);
  const at::Tensor y = projects_y_(ctx);
  const at::Tensor qpos = pos.cross_q.unsqueeze(0).expand({N, -1, -1});
  const at::Tensor kpos = pos.cross_k.unsqueeze(0).expand({N, -1, -1});
  const at::Tensor spos = pos.self.unsqueeze(0).expand({N, -1, -1});
  for (const auto& b : blocks_) x = b(x, y, qpos, kpos, spos);
  return linear_out_(x);
}

void Adapter::ZeroOutputProjection() {
  linear_out_.w = at::zeros_like(linear_out_.w);
  linear_out_.b = at::zeros_like(linear_out_.b);
}

}  // namespace dage::net
