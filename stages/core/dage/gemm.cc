#include "stages/core/dage/gemm.h"

#include <dnnl.h>

#include <algorithm>
#include <atomic>
#include <vector>
#include <stdexcept>
#include <string>

namespace dage::net {

namespace {
std::atomic<GemmBackend> g_backend{GemmBackend::kOneDnn};

// Row-major C = alpha op(A) op(B) + beta C.
void Sgemm(char transa, char transb, int64_t m, int64_t n, int64_t k, float alpha, const float* a, int64_t lda, const float* b,
           int64_t ldb, float beta, float* c, int64_t ldc) {
  const dnnl_status_t s = dnnl_sgemm(transa, transb, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc);
  if (s != dnnl_success)
    throw std::runtime_error("oneDNN sgemm failed (status " + std::to_string(int(s)) + ") on a " + std::to_string(m) + "x" +
                             std::to_string(k) + " by " + std::to_string(k) + "x" + std::to_string(n) + " product");
}

// A view whose last dimension is dense, so that each (b, h) slice is a row-major matrix with a
// row stride of stride(2).
at::Tensor RowsDense(const at::Tensor& t) { return t.stride(-1) == 1 ? t : t.contiguous(); }
}  // namespace

void SetGemmBackend(GemmBackend backend) { g_backend.store(backend); }
GemmBackend CurrentGemmBackend() { return g_backend.load(); }
bool UsesOneDnn(const at::Tensor& t) { return g_backend.load() == GemmBackend::kOneDnn && t.is_cpu() && t.scalar_type() == at::kFloat; }

at::Tensor LinearProduct(const at::Tensor& x, const at::Tensor& w, const at::Tensor& b) {
  if (!UsesOneDnn(x) || w.scalar_type() != at::kFloat) return at::linear(x, w, b);
  const at::Tensor xc = x.contiguous(), wc = w.contiguous();
  const int64_t K = x.size(-1), N = w.size(0), M = K ? xc.numel() / K : 0;
  std::vector<int64_t> sizes = x.sizes().vec();
  sizes.back() = N;
  at::Tensor out = at::empty(sizes, x.options());
  if (M == 0 || N == 0) return out;
  // The bias goes in first and the product adds to it (beta = 1): one pass over the output.
  if (b.defined())
    out.view({M, N}).copy_(b.expand({M, N}));
  Sgemm('N', 'T', M, N, K, 1.0f, xc.data_ptr<float>(), K, wc.data_ptr<float>(), K, b.defined() ? 1.0f : 0.0f, out.data_ptr<float>(), N);
  return out;
}

at::Tensor HeadsAttention(const at::Tensor& q_in, const at::Tensor& k_in, const at::Tensor& v_in, double scale, int64_t max_score_bytes) {
  const int64_t B = q_in.size(0), H = q_in.size(1), N = q_in.size(2), M = k_in.size(2), D = q_in.size(3), Dv = v_in.size(3);
  TORCH_CHECK(UsesOneDnn(q_in) && UsesOneDnn(k_in) && UsesOneDnn(v_in), "HeadsAttention takes fp32 CPU tensors with the oneDNN backend");
  const at::Tensor q = RowsDense(q_in), k = RowsDense(k_in), v = RowsDense(v_in);
  at::Tensor out = at::empty({B, N, H * Dv}, q.options());
  if (B * H * N == 0) return out;
  // Query rows per block: the whole head unless its scores would exceed the budget.
  const int64_t rows = std::clamp<int64_t>(max_score_bytes / std::max<int64_t>(M * int64_t(sizeof(float)), 1), 1, N);
  at::Tensor scores = at::empty({rows, M}, q.options()), probs = at::empty({rows, M}, q.options());
  const float* qp = q.data_ptr<float>();
  const float* kp = k.data_ptr<float>();
  const float* vp = v.data_ptr<float>();
  float* op = out.data_ptr<float>();
  for (int64_t bi = 0; bi < B; ++bi) {
    for (int64_t h = 0; h < H; ++h) {
      for (int64_t r0 = 0; r0 < N; r0 += rows) {
        const int64_t n = std::min(rows, N - r0);
        at::Tensor s = scores.narrow(0, 0, n), p = probs.narrow(0, 0, n);
        Sgemm('N', 'T', n, M, D, float(scale), qp + bi * q.stride(0) + h * q.stride(1) + r0 * q.stride(2), q.stride(2),
              kp + bi * k.stride(0) + h * k.stride(1), k.stride(2), 0.0f, s.data_ptr<float>(), M);
        at::_softmax_out(p, s, 1, false);
        Sgemm('N', 'N', n, Dv, M, 1.0f, p.data_ptr<float>(), M, vp + bi * v.stride(0) + h * v.stride(1), v.stride(2), 0.0f,
              op + (bi * N + r0) * H * Dv + h * Dv, H * Dv);
      }
    }
  }
  return out;
}

}  // namespace dage::net
