#include "stages/core/dage/layers.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace dage::net {

namespace {
int64_t g_score_budget_bytes = int64_t(256) << 20;  // 256 MiB of attention scores at a time

at::Tensor RotateHalf(const at::Tensor& x) {
  const int64_t h = x.size(-1) / 2;
  return at::cat({-x.slice(-1, h), x.slice(-1, 0, h)}, -1);
}

// cos/sin tables (L, D) for positions 0..L-1 at the given position scale; computed with the same
// tensor operations as the official RoPE so the angles agree to the bit.
std::pair<at::Tensor, at::Tensor> CosSin(int64_t D, int64_t L, double base, double scale) {
  const at::Tensor inv_freq = at::reciprocal(at::pow(base, at::arange(0, D, 2, at::kLong).to(at::kFloat) / D)) * 1.0;
  at::Tensor t = at::arange(L, at::TensorOptions().dtype(at::kFloat));
  if (scale != 1.0) t = t * scale;
  at::Tensor freqs = at::einsum("i,j->ij", {t, inv_freq});
  freqs = at::cat({freqs, freqs}, -1);
  return {freqs.cos(), freqs.sin()};
}

at::Tensor Apply1D(const at::Tensor& tokens, const at::Tensor& pos1d, const std::pair<at::Tensor, at::Tensor>& cs) {
  const at::Tensor cos = at::embedding(cs.first, pos1d).unsqueeze(1);
  const at::Tensor sin = at::embedding(cs.second, pos1d).unsqueeze(1);
  return tokens * cos + RotateHalf(tokens) * sin;
}
}  // namespace

void SetAttentionScoreBudget(int64_t bytes) { g_score_budget_bytes = std::max<int64_t>(bytes, 1 << 20); }

Linear::Linear(ParamStore& p, const std::string& prefix, int64_t in, int64_t out)
    : w(p.Get(prefix + "weight", {out, in})), b(p.Get(prefix + "bias", {out})) {}

LayerNorm::LayerNorm(ParamStore& p, const std::string& prefix, int64_t d, double e)
    : w(p.Get(prefix + "weight", {d})), b(p.Get(prefix + "bias", {d})), dim(d), eps(e) {}

Mlp::Mlp(ParamStore& p, const std::string& prefix, int64_t dim, int64_t hidden)
    : fc1(p, prefix + "fc1.", dim, hidden), fc2(p, prefix + "fc2.", hidden, dim) {}

at::Tensor Rope2D::operator()(const at::Tensor& tokens, const at::Tensor& positions) const {
  const int64_t D = tokens.size(3) / 2;
  const at::Tensor py = positions.select(2, 0), px = positions.select(2, 1);
  std::pair<at::Tensor, at::Tensor> cs_y, cs_x;
  if (interpolated_max_len > 0) {
    const int64_t Ly = py.max().item<int64_t>() + 1, Lx = px.max().item<int64_t>() + 1;
    const double sy = Ly > interpolated_max_len ? double(interpolated_max_len) / Ly : 1.0;
    const double sx = Lx > interpolated_max_len ? double(interpolated_max_len) / Lx : 1.0;
    cs_y = CosSin(D, Ly, base, sy);
    cs_x = CosSin(D, Lx, base, sx);
  } else {
    cs_y = CosSin(D, positions.max().item<int64_t>() + 1, base, 1.0);
    cs_x = cs_y;
  }
  auto halves = tokens.chunk(2, -1);
  return at::cat({Apply1D(halves[0], py, cs_y), Apply1D(halves[1], px, cs_x)}, -1);
}

at::Tensor MultiHeadAttention(const at::Tensor& q_in, const at::Tensor& k, const at::Tensor& v) {
  const int64_t B = q_in.size(0), H = q_in.size(1), N = q_in.size(2), M = k.size(2), D = q_in.size(3);
  if (UsesOneDnn(q_in)) return HeadsAttention(q_in, k, v, std::pow(double(D), -0.5), g_score_budget_bytes);
  const at::Tensor q = q_in * std::pow(double(D), -0.5);
  const at::Tensor kt = k.transpose(-2, -1);
  const int64_t row_bytes = B * H * M * int64_t(sizeof(float));
  const int64_t chunk = std::max<int64_t>(1, g_score_budget_bytes / std::max<int64_t>(row_bytes, 1));
  const auto heads_side_by_side = [&](const at::Tensor& o) { return o.transpose(1, 2).reshape({B, N, H * v.size(3)}); };
  if (chunk >= N) return heads_side_by_side(at::matmul(at::softmax(at::matmul(q, kt), -1), v));
  at::Tensor out = at::empty({B, H, N, v.size(3)}, q.options());
  for (int64_t s = 0; s < N; s += chunk) {
    const int64_t e = std::min(N, s + chunk);
    out.slice(2, s, e).copy_(at::matmul(at::softmax(at::matmul(q.slice(2, s, e), kt), -1), v));
  }
  return heads_side_by_side(out);
}

SelfAttention::SelfAttention(ParamStore& p, const std::string& prefix, int64_t dim, int64_t h, bool qk_norm, double qk_eps, const Rope2D* r)
    : qkv(p, prefix + "qkv.", dim, 3 * dim), rope(r), heads(h) {
  if (qk_norm) {
    q_norm.emplace(p, prefix + "q_norm.", dim / h, qk_eps);
    k_norm.emplace(p, prefix + "k_norm.", dim / h, qk_eps);
  }
  proj = Linear(p, prefix + "proj.", dim, dim);
}

at::Tensor SelfAttention::operator()(const at::Tensor& x, const at::Tensor& pos) const {
  const int64_t B = x.size(0), N = x.size(1), C = x.size(2);
  const at::Tensor qkv_t = qkv(x).reshape({B, N, 3, heads, C / heads}).permute({2, 0, 3, 1, 4});
  at::Tensor q = qkv_t[0], k = qkv_t[1], v = qkv_t[2];
  if (q_norm) q = (*q_norm)(q), k = (*k_norm)(k);
  if (rope) q = (*rope)(q, pos), k = (*rope)(k, pos);
  return proj(MultiHeadAttention(q, k, v));
}

CrossAttention::CrossAttention(ParamStore& p, const std::string& prefix, int64_t dim, int64_t h, const Rope2D* r)
    : q_proj(p, prefix + "q_proj.", dim, dim), k_proj(p, prefix + "k_proj.", dim, dim), v_proj(p, prefix + "v_proj.", dim, dim),
      proj(p, prefix + "proj.", dim, dim), rope(r), heads(h) {}

at::Tensor CrossAttention::operator()(const at::Tensor& x, const at::Tensor& ctx, const at::Tensor& qpos, const at::Tensor& kpos) const {
  const int64_t B = x.size(0), N = x.size(1), C = x.size(2), M = ctx.size(1);
  at::Tensor q = q_proj(x).reshape({B, N, heads, C / heads}).permute({0, 2, 1, 3});
  at::Tensor k = k_proj(ctx).reshape({B, M, heads, C / heads}).permute({0, 2, 1, 3});
  const at::Tensor v = v_proj(ctx).reshape({B, M, heads, C / heads}).permute({0, 2, 1, 3});
  if (rope) q = (*rope)(q, qpos), k = (*rope)(k, kpos);
  return proj(MultiHeadAttention(q, k, v));
}

SelfBlock::SelfBlock(ParamStore& p, const std::string& prefix, const BlockOptions& o)
    : norm1(p, prefix + "norm1.", o.dim, o.ln_eps),
      attn(p, prefix + "attn.", o.dim, o.heads, o.qk_norm, o.qk_norm_eps, o.rope) {
  if (o.layerscale) ls1 = p.Get(prefix + "ls1.gamma", {o.dim});
  norm2 = LayerNorm(p, prefix + "norm2.", o.dim, o.ln_eps);
  mlp = Mlp(p, prefix + "mlp.", o.dim, int64_t(o.dim * o.mlp_ratio));
  if (o.layerscale) ls2 = p.Get(prefix + "ls2.gamma", {o.dim});
}

at::Tensor SelfBlock::operator()(at::Tensor x, const at::Tensor& pos) const {
  at::Tensor a = attn(norm1(x), pos);
  if (ls1.defined()) a = a * ls1;
  x = x + a;
  at::Tensor m = mlp(norm2(x));
  if (ls2.defined()) m = m * ls2;
  return x + m;
}

CrossBlock::CrossBlock(ParamStore& p, const std::string& prefix, const BlockOptions& o, const Rope2D* self_rope, bool cf)
    : norm1(p, prefix + "norm1.", o.dim, o.ln_eps),
      attn(p, prefix + "attn.", o.dim, o.heads, false, 0, self_rope),
      norm2(p, prefix + "norm2.", o.dim, o.ln_eps),
      norm_y(p, prefix + "norm_y.", o.dim, o.ln_eps),
      cross_attn(p, prefix + "cross_attn.", o.dim, o.heads, o.rope),
      norm3(p, prefix + "norm3.", o.dim, o.ln_eps),
      mlp(p, prefix + "mlp.", o.dim, int64_t(o.dim * o.mlp_ratio)),
      cross_first(cf) {}

at::Tensor CrossBlock::operator()(at::Tensor x, const at::Tensor& ctx, const at::Tensor& qpos, const at::Tensor& kpos,
                                  const at::Tensor& self_pos) const {
  const at::Tensor y = norm_y(ctx);
  if (cross_first) {
    x = x + cross_attn(norm2(x), y, qpos, kpos);
    x = x + attn(norm1(x), self_pos);
  } else {
    x = x + attn(norm1(x), self_pos);
    x = x + cross_attn(norm2(x), y, qpos, kpos);
  }
  return x + mlp(norm3(x));
}

CrossOnlyBlock::CrossOnlyBlock(ParamStore& p, const std::string& prefix, const BlockOptions& o)
    : norm2(p, prefix + "norm2.", o.dim, o.ln_eps),
      norm_y(p, prefix + "norm_y.", o.dim, o.ln_eps),
      cross_attn(p, prefix + "cross_attn.", o.dim, o.heads, nullptr),
      norm3(p, prefix + "norm3.", o.dim, o.ln_eps),
      mlp(p, prefix + "mlp.", o.dim, int64_t(o.dim * o.mlp_ratio)) {}

at::Tensor CrossOnlyBlock::operator()(at::Tensor x, const at::Tensor& ctx) const {
  x = x + cross_attn(norm2(x), norm_y(ctx));
  return x + mlp(norm3(x));
}

void DeclareUnusedSelfBlock(ParamStore& p, const std::string& prefix, int64_t dim, double mlp_ratio) {
  const int64_t hid = int64_t(dim * mlp_ratio);
  for (const char* n : {"norm1.", "norm2."}) {
    p.Unused(prefix + n + "weight", {dim});
    p.Unused(prefix + n + "bias", {dim});
  }
  p.Unused(prefix + "attn.qkv.weight", {3 * dim, dim});
  p.Unused(prefix + "attn.qkv.bias", {3 * dim});
  p.Unused(prefix + "attn.proj.weight", {dim, dim});
  p.Unused(prefix + "attn.proj.bias", {dim});
  p.Unused(prefix + "mlp.fc1.weight", {hid, dim});
  p.Unused(prefix + "mlp.fc1.bias", {hid});
  p.Unused(prefix + "mlp.fc2.weight", {dim, hid});
  p.Unused(prefix + "mlp.fc2.bias", {dim});
}

}  // namespace dage::net
