// Building blocks shared by every transformer of the network: Linear, LayerNorm, MLP, 2D RoPE,
// attention computed in query chunks, and the block types (self, cross, cross-only), each loading
// its weights under the official key names (prefix + "norm1.weight", "attn.qkv.weight", ...).
#pragma once
#include <ATen/ATen.h>

#include <optional>
#include <string>

#include "stages/core/dage/gemm.h"
#include "stages/core/dage/params.h"

namespace dage::net {

struct Linear {
  at::Tensor w, b;
  Linear() = default;
  Linear(ParamStore& p, const std::string& prefix, int64_t in, int64_t out);
  at::Tensor operator()(const at::Tensor& x) const { return LinearProduct(x, w, b); }
};

struct LayerNorm {
  at::Tensor w, b;
  int64_t dim = 0;
  double eps = 1e-6;
  LayerNorm() = default;
  LayerNorm(ParamStore& p, const std::string& prefix, int64_t dim, double eps);
  at::Tensor operator()(const at::Tensor& x) const { return at::layer_norm(x, {dim}, w, b, eps); }
};

struct Mlp {  // fc1 -> exact GELU -> fc2
  Linear fc1, fc2;
  Mlp() = default;
  Mlp(ParamStore& p, const std::string& prefix, int64_t dim, int64_t hidden);
  at::Tensor operator()(const at::Tensor& x) const { return fc2(at::gelu(fc1(x))); }
};

// 2D rotary embedding: the first half of each head's channels rotates with the row, the second
// with the column. With interpolated_max_len > 0, an axis whose largest position + 1 exceeds it has
// its positions scaled by max_len / L (positional interpolation, as the adapter's self-attention).
struct Rope2D {
  double base = 100.0;
  int interpolated_max_len = 0;
  // tokens (B, heads, N, D), positions (B, N, 2) int64 (row, col).
  at::Tensor operator()(const at::Tensor& tokens, const at::Tensor& positions) const;
};

// softmax((q * D^-1/2) k^T) v over (B, heads, N, D), returned as (B, N, heads * D). With oneDNN
// (gemm.h) one head at a time, with libtorch's matmul all heads at once; both in blocks of query
// rows so that no score matrix larger than the budget (bytes) exists at once. Memory stays
// bounded at any token count.
at::Tensor MultiHeadAttention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v);
void SetAttentionScoreBudget(int64_t bytes);

struct SelfAttention {  // fused qkv projection, optional qk-norm, optional RoPE
  Linear qkv, proj;
  std::optional<LayerNorm> q_norm, k_norm;
  const Rope2D* rope = nullptr;
  int64_t heads = 1;
  SelfAttention() = default;
  SelfAttention(ParamStore& p, const std::string& prefix, int64_t dim, int64_t heads, bool qk_norm, double qk_eps, const Rope2D* rope);
  at::Tensor operator()(const at::Tensor& x, const at::Tensor& pos = {}) const;
};

struct CrossAttention {  // separate q/k/v projections, optional RoPE on queries and keys
  Linear q_proj, k_proj, v_proj, proj;
  const Rope2D* rope = nullptr;
  int64_t heads = 1;
  CrossAttention() = default;
  CrossAttention(ParamStore& p, const std::string& prefix, int64_t dim, int64_t heads, const Rope2D* rope);
  at::Tensor operator()(const at::Tensor& x, const at::Tensor& ctx, const at::Tensor& qpos = {}, const at::Tensor& kpos = {}) const;
};

struct BlockOptions {
  int64_t dim = 0, heads = 1;
  double mlp_ratio = 4, ln_eps = 1e-6;
  bool layerscale = false;
  bool qk_norm = false;
  double qk_norm_eps = 1e-5;
  const Rope2D* rope = nullptr;
};

// Pre-norm block: x += LS1(Attn(LN1(x))); x += LS2(MLP(LN2(x))). DINOv2 and Pi3 blocks.
struct SelfBlock {
  LayerNorm norm1, norm2;
  SelfAttention attn;
  Mlp mlp;
  at::Tensor ls1, ls2;  // undefined without LayerScale
  SelfBlock() = default;
  SelfBlock(ParamStore& p, const std::string& prefix, const BlockOptions& o);
  at::Tensor operator()(at::Tensor x, const at::Tensor& pos = {}) const;
};

// Adapter block: y = LN_y(ctx); x += CrossAttn(LN2(x), y); x += SelfAttn(LN1(x)); x += MLP(LN3(x))
// (self-attention first when cross_first is false).
struct CrossBlock {
  LayerNorm norm1, norm2, norm_y, norm3;
  SelfAttention attn;
  CrossAttention cross_attn;
  Mlp mlp;
  bool cross_first = true;
  CrossBlock() = default;
  CrossBlock(ParamStore& p, const std::string& prefix, const BlockOptions& o, const Rope2D* self_rope, bool cross_first);
  at::Tensor operator()(at::Tensor x, const at::Tensor& ctx, const at::Tensor& qpos, const at::Tensor& kpos, const at::Tensor& self_pos) const;
};

// cls_decoder cross block: x += CrossAttn(LN2(x), LN_y(ctx)); x += MLP(LN3(x)).
struct CrossOnlyBlock {
  LayerNorm norm2, norm_y, norm3;
  CrossAttention cross_attn;
  Mlp mlp;
  CrossOnlyBlock() = default;
  CrossOnlyBlock(ParamStore& p, const std::string& prefix, const BlockOptions& o);
  at::Tensor operator()(at::Tensor x, const at::Tensor& ctx) const;
};

// Declares the keys of a block that the checkpoint holds but inference does not use.
void DeclareUnusedSelfBlock(ParamStore& p, const std::string& prefix, int64_t dim, double mlp_ratio);

}  // namespace dage::net
