#include "stages/core/dage/vit_encoder.h"

#include <cmath>

namespace dage::net {

VitEncoder::VitEncoder(ParamStore& p, const std::string& prefix, const VitConfig& c, int patch_size, bool has_mask_token)
    : cfg_(c), patch_(patch_size) {
  const int64_t C = c.embed_dim;
  cls_token_ = p.Get(prefix + "cls_token", {1, 1, C});
  if (has_mask_token) p.Unused(prefix + "mask_token", {1, C});
  pos_embed_ = p.Get(prefix + "pos_embed", {1, int64_t(c.pos_embed_grid) * c.pos_embed_grid + 1, C});
  if (c.num_register_tokens > 0) register_tokens_ = p.Get(prefix + "register_tokens", {1, c.num_register_tokens, C});
  patch_w_ = p.Get(prefix + "patch_embed.proj.weight", {C, 3, patch_size, patch_size});
  patch_b_ = p.Get(prefix + "patch_embed.proj.bias", {C});
  BlockOptions o;
  o.dim = C;
  o.heads = c.num_heads;
  o.mlp_ratio = c.mlp_ratio;
  o.ln_eps = c.ln_eps;
  o.layerscale = true;
  for (int i = 0; i < c.depth; ++i) blocks_.emplace_back(p, prefix + "blocks." + std::to_string(i) + ".", o);
  norm_ = LayerNorm(p, prefix + "norm.", C, c.ln_eps);
}

at::Tensor VitEncoder::PositionEmbedding(int64_t rows, int64_t cols) const {
  const int64_t M = cfg_.pos_embed_grid, C = pos_embed_.size(2);
  // DINOv2 skips the resize only for the square native grid.
  if (rows == M && cols == M) return pos_embed_;
  const at::Tensor cls = pos_embed_.select(1, 0);
  const at::Tensor grid = pos_embed_.slice(1, 1).reshape({1, M, M, C}).permute({0, 3, 1, 2});
  at::Tensor resized;
  if (cfg_.pos_offset != 0.0) {
    // Scale factors handed to the kernel (not the output size): the source coordinates use them.
    const double sy = double(rows + cfg_.pos_offset) / M, sx = double(cols + cfg_.pos_offset) / M;
    const int64_t oy = int64_t(std::floor(double(M) * sy)), ox = int64_t(std::floor(double(M) * sx));
    if (cfg_.pos_antialias)
      resized = at::_upsample_bicubic2d_aa(grid, {oy, ox}, false, sy, sx);
    else
      resized = at::upsample_bicubic2d(grid, {oy, ox}, false, sy, sx);
  } else if (cfg_.pos_antialias) {
    resized = at::_upsample_bicubic2d_aa(grid, {rows, cols}, false, c10::nullopt, c10::nullopt);
  } else {
    resized = at::upsample_bicubic2d(grid, {rows, cols}, false, c10::nullopt, c10::nullopt);
  }
  TORCH_CHECK(resized.size(2) == rows && resized.size(3) == cols, "position embedding resize gave the wrong grid");
  resized = resized.permute({0, 2, 3, 1}).reshape({1, -1, C});
  return at::cat({cls.unsqueeze(0), resized}, 1);
}

at::Tensor VitEncoder::PrepareTokens(const at::Tensor& image) const {
  const int64_t N = image.size(0), rows = image.size(2) / patch_, cols = image.size(3) / patch_;
  at::Tensor x = at::conv2d(image, patch_w_, patch_b_, {patch_, patch_});
  x = x.flatten(2).transpose(1, 2);
  x = at::cat({cls_token_.expand({N, -1, -1}), x}, 1);
  x = x + PositionEmbedding(rows, cols);
  if (register_tokens_.defined())
    x = at::cat({x.slice(1, 0, 1), register_tokens_.expand({N, -1, -1}), x.slice(1, 1)}, 1);
  return x;
}

}  // namespace dage::net
