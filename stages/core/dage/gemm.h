// The matrix products of the transformers (every Linear and the two products of attention),
// computed with oneDNN's sgemm instead of libtorch's BLAS call.
//
// Why: libtorch 1.13 sends fp32 matmuls to OpenBLAS, whose kernels are chosen once per process
// (OPENBLAS_CORETYPE or its own CPU detection; Debian's 0.3.21 knows no AVX-512 core newer than
// Cooper Lake, and a Haswell setting keeps 256-bit kernels on any CPU). oneDNN, which libtorch already links for its
// convolutions, generates its GEMM kernels at run time for the instruction set the CPU reports;
// on an AVX-512 CPU that is about twice the throughput of the 256-bit kernels, measured in
// `bench/dage_net_bench --benchmark_filter=Gemm`. On a CPU without AVX-512 oneDNN's AVX2 kernels
// run instead. The numbers differ from libtorch's only by summation order (float rounding).
#pragma once
#include <ATen/ATen.h>

namespace dage::net {

enum class GemmBackend {
  kOneDnn,    // oneDNN sgemm (the default)
  kLibtorch,  // at::linear / at::matmul (OpenBLAS): the behaviour before, for side-by-side benchmarks
};
void SetGemmBackend(GemmBackend backend);
GemmBackend CurrentGemmBackend();
// Whether the products of t go through oneDNN: the oneDNN backend, and an fp32 CPU tensor.
bool UsesOneDnn(const at::Tensor& t);

// x (..., K) times w^T (w is (N, K), as nn.Linear stores it) plus b (N): (..., N).
at::Tensor LinearProduct(const at::Tensor& x, const at::Tensor& w, const at::Tensor& b);

// softmax(scale q k^T) v for q (B, H, N, D), k (B, H, M, D), v (B, H, M, Dv), returned as
// (B, N, H * Dv): the heads side by side, the layout the output projection reads. One head's
// scores exist at a time, in blocks of query rows of at most max_score_bytes. Only for tensors
// that UsesOneDnn; MultiHeadAttention (layers.h) chooses between it and libtorch's products.
at::Tensor HeadsAttention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v, double scale, int64_t max_score_bytes);

}  // namespace dage::net
