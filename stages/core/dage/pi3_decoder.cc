#include "stages/core/dage/pi3_decoder.h"

namespace dage::net {

at::Tensor DecoderPositions(int64_t frames, int64_t rows, int64_t cols, int64_t registers) {
  const auto opt = at::TensorOptions().dtype(at::kLong);
  const at::Tensor grid = at::cartesian_prod({at::arange(rows, opt), at::arange(cols, opt)}).view({1, rows * cols, 2}) + 1;
  const at::Tensor special = at::zeros({1, registers, 2}, opt);
  return at::cat({special, grid}, 1).expand({frames, -1, -1}).contiguous();
}

Pi3Decoder::Pi3Decoder(ParamStore& p, const NetConfig& c, const Rope2D* rope) : registers_(c.decoder.num_register_tokens) {
  BlockOptions o;
  o.dim = c.decoder.embed_dim;
  o.heads = c.decoder.num_heads;
  o.mlp_ratio = c.decoder.mlp_ratio;
  o.ln_eps = c.decoder.ln_eps;
  o.layerscale = true;
  o.qk_norm = true;
  o.qk_norm_eps = c.decoder.qk_norm_eps;
  o.rope = rope;
  for (int i = 0; i < c.decoder.depth; ++i) blocks_.emplace_back(p, "decoder." + std::to_string(i) + ".", o);
  register_token_ = p.Get("register_token", {1, 1, registers_, c.decoder.embed_dim});
}

at::Tensor Pi3Decoder::operator()(const at::Tensor& tokens, const at::Tensor& pos) const {
  const int64_t N = tokens.size(0), C = tokens.size(2);
  at::Tensor hidden = at::cat({register_token_.reshape({1, registers_, C}).expand({N, -1, -1}), tokens}, 1);
  const int64_t T = hidden.size(1);
  const at::Tensor pos_global = pos.reshape({1, N * T, 2});
  std::vector<at::Tensor> last_two;
  const int depth = int(blocks_.size());
  for (int i = 0; i < depth; ++i) {
    if (i % 2 == 0)
      hidden = blocks_[i](hidden.reshape({N, T, C}), pos);
    else
      hidden = blocks_[i](hidden.reshape({1, N * T, C}), pos_global);
    if (i >= depth - 2) last_two.push_back(hidden.reshape({N, T, C}));
  }
  return at::cat(last_two, -1);
}

FrameDecoder::FrameDecoder(ParamStore& p, const std::string& prefix, int64_t in_dim, int64_t dim, int depth, int64_t heads,
                           double mlp_ratio, double ln_eps, int64_t out_dim, const Rope2D* rope)
    : projects_(p, prefix + "projects.", in_dim, dim) {
  BlockOptions o;
  o.dim = dim;
  o.heads = heads;
  o.mlp_ratio = mlp_ratio;
  o.ln_eps = ln_eps;
  o.rope = rope;
  for (int i = 0; i < depth; ++i) blocks_.emplace_back(p, prefix + "blocks." + std::to_string(i) + ".", o);
  linear_out_ = Linear(p, prefix + "linear_out.", dim, out_dim);
}

at::Tensor FrameDecoder::operator()(const at::Tensor& x, const at::Tensor& pos) const {
  at::Tensor h = projects_(x);
  for (const auto& b : blocks_) h = b(h, pos);
  return linear_out_(h);
}

}  // namespace dage::net
