#include "stages/core/dage/cls_decoder.h"

namespace dage::net {

MetricScaleHead::MetricScaleHead(ParamStore& p, const NetConfig& c)
    : projects_x_(p, "cls_decoder.projects_x.", c.cls_decoder.in_dim, c.cls_decoder.embed_dim),
      projects_y_(p, "cls_decoder.projects_y.", c.cls_decoder.context_dim, c.cls_decoder.embed_dim) {
  const auto& d = c.cls_decoder;
  BlockOptions cross;
  cross.dim = d.embed_dim;
  cross.heads = d.num_heads;
  cross.mlp_ratio = d.mlp_ratio;
  cross.ln_eps = d.ln_eps;
  BlockOptions self = cross;
  self.layerscale = true;
  self.qk_norm = true;
  self.qk_norm_eps = d.qk_norm_eps;
  for (int i = 0; i < d.depth; ++i) cross_.emplace_back(p, "cls_decoder.cross_blocks." + std::to_string(i) + ".", cross);
  for (int i = 0; i < d.depth; ++i) self_.emplace_back(p, "cls_decoder.self_blocks." + std::to_string(i) + ".", self);
  linear_out_ = Linear(p, "cls_decoder.linear_out.", d.embed_dim, d.out_dim);
  const auto& dims = c.scale_head_dims;
  for (size_t i = 0; i + 1 < dims.size(); ++i) mlp_.emplace_back(p, "hr_scale_head." + std::to_string(2 * i) + ".", dims[i], dims[i + 1]);
}

MetricScaleOutput MetricScaleHead::operator()(const at::Tensor& cls, const std::vector<at::Tensor>& contexts) const {
  const int64_t N = cls.size(0);
  at::Tensor h = projects_x_(cls.unsqueeze(1));  // (N, 1, C)
  const int64_t C = h.size(2);
  for (size_t i = 0; i < cross_.size(); ++i) {
    std::vector<at::Tensor> per_frame;
    for (int64_t f = 0; f < N; ++f) per_frame.push_back(cross_[i](h.slice(0, f, f + 1), contexts[f]));
    h = at::cat(per_frame, 0);
    h = self_[i](h.reshape({1, N, C})).reshape({N, 1, C});
  }
  MetricScaleOutput out;
  out.cls_decoder_out = linear_out_(h);
  const at::Tensor fused = out.cls_decoder_out + cls.unsqueeze(1);           // (N, 1, C)
  out.pooled_cls = at::adaptive_avg_pool1d(fused.permute({1, 2, 0}), {1}).squeeze(-1);  // (1, C)
  at::Tensor x = out.pooled_cls;
  for (size_t i = 0; i < mlp_.size(); ++i) {
    x = mlp_[i](x);
    if (i + 1 < mlp_.size()) x = at::relu(x);
  }
  out.log_scale = x;
  out.scale = x.exp();
  return out;
}

}  // namespace dage::net
