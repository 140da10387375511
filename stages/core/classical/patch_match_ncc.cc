#include "stages/core/classical/patch_match_ncc.h"

#include <algorithm>
#include <cmath>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define DAGE_NCC_AVX2 1
#endif

namespace dage {
namespace {

// Baseline version (any CPU): the compiler vectorises what it can.
float NccPortable(const RefWindowView& ref, const WarpedWindow& hw, const SourcePlane& src) {
  const float max_u = float(src.w - 1), max_v = float(src.h - 1);
  const float* __restrict quad = src.quad;
  const int stride = src.w;
  const float* __restrict dx = ref.dx;
  const float* __restrict dy = ref.dy;
  const float* __restrict w = ref.w;
  const float* __restrict a = ref.a;
  float s1 = 0.f, s2 = 0.f, s3 = 0.f;
#pragma omp simd reduction(+ : s1, s2, s3)
  for (int k = 0; k < ref.n; ++k) {
    const float pz = hw.bz + dx[k] * hw.ez + dy[k] * hw.fz;
    const float iz = 1.f / pz;
    const float u = std::min(std::max((hw.bx + dx[k] * hw.ex + dy[k] * hw.fx) * iz, 0.f), max_u);
    const float v = std::min(std::max((hw.by + dx[k] * hw.ey + dy[k] * hw.fy) * iz, 0.f), max_v);
    const int x0 = int(u), y0 = int(v);
    const float tx = u - float(x0), ty = v - float(y0);
    const float* q = quad + 4 * (y0 * stride + x0);
    const float top = q[0] + tx * (q[1] - q[0]);
    const float bottom = q[2] + tx * (q[3] - q[2]);
    const float s = top + ty * (bottom - top);
    s1 += w[k] * s;
    s2 += w[k] * s * s;
    s3 += a[k] * s;
  }
  const float var = s2 - s1 * s1;
  if (!(var > 1e-7f)) return 2.f;
  return std::clamp(1.f - s3 / std::sqrt(var), 0.f, 2.f);
}

#ifdef DAGE_NCC_AVX2
__attribute__((target("avx2,fma"))) inline float HorizontalSum(__m256 v) {
  const __m128 s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  const __m128 t = _mm_add_ps(s, _mm_movehl_ps(s, s));
  return _mm_cvtss_f32(_mm_add_ss(t, _mm_shuffle_ps(t, t, 1)));
}

// AVX2 + FMA: 8 samples per step. Each sample's four taps come with one 16-byte load and are
// transposed into four vectors (hardware gathers are slow on CPUs with the Downfall microcode).
__attribute__((target("avx2,fma"))) float NccAvx2(const RefWindowView& ref, const WarpedWindow& hw, const SourcePlane& src) {
  const __m256 zero = _mm256_setzero_ps();
  const __m256 max_u = _mm256_set1_ps(float(src.w - 1)), max_v = _mm256_set1_ps(float(src.h - 1));
  const __m256 bx = _mm256_set1_ps(hw.bx), by = _mm256_set1_ps(hw.by), bz = _mm256_set1_ps(hw.bz);
  const __m256 ex = _mm256_set1_ps(hw.ex), ey = _mm256_set1_ps(hw.ey), ez = _mm256_set1_ps(hw.ez);
  const __m256 fx = _mm256_set1_ps(hw.fx), fy = _mm256_set1_ps(hw.fy), fz = _mm256_set1_ps(hw.fz);
  const __m256i stride = _mm256_set1_epi32(src.w);
  const float* quad = src.quad;
  alignas(32) int id[8];
  __m256 s1 = zero, s2 = zero, s3 = zero;
  for (int k = 0; k < ref.n; k += 8) {
    const __m256 dx = _mm256_loadu_ps(ref.dx + k), dy = _mm256_loadu_ps(ref.dy + k);
    const __m256 pz = _mm256_fmadd_ps(dx, ez, _mm256_fmadd_ps(dy, fz, bz));
    const __m256 iz = _mm256_div_ps(_mm256_set1_ps(1.f), pz);
    __m256 u = _mm256_mul_ps(_mm256_fmadd_ps(dx, ex, _mm256_fmadd_ps(dy, fx, bx)), iz);
    __m256 v = _mm256_mul_ps(_mm256_fmadd_ps(dx, ey, _mm256_fmadd_ps(dy, fy, by)), iz);
    u = _mm256_min_ps(_mm256_max_ps(u, zero), max_u);
    v = _mm256_min_ps(_mm256_max_ps(v, zero), max_v);
    const __m256i x0 = _mm256_cvttps_epi32(u), y0 = _mm256_cvttps_epi32(v);
    const __m256 tx = _mm256_sub_ps(u, _mm256_cvtepi32_ps(x0)), ty = _mm256_sub_ps(v, _mm256_cvtepi32_ps(y0));
    _mm256_store_si256(reinterpret_cast<__m256i*>(id), _mm256_slli_epi32(_mm256_add_epi32(_mm256_mullo_epi32(y0, stride), x0), 2));
    // Rows j and j+4 share a register: after the 4x4 transposes the lanes are in sample order.
    const __m256 r0 = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_load_ps(quad + id[0])), _mm_load_ps(quad + id[4]), 1);
    const __m256 r1 = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_load_ps(quad + id[1])), _mm_load_ps(quad + id[5]), 1);
    const __m256 r2 = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_load_ps(quad + id[2])), _mm_load_ps(quad + id[6]), 1);
    const __m256 r3 = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_load_ps(quad + id[3])), _mm_load_ps(quad + id[7]), 1);
    const __m256 t0 = _mm256_unpacklo_ps(r0, r1), t1 = _mm256_unpackhi_ps(r0, r1);
    const __m256 t2 = _mm256_unpacklo_ps(r2, r3), t3 = _mm256_unpackhi_ps(r2, r3);
    const __m256 p00 = _mm256_shuffle_ps(t0, t2, 0x44), p01 = _mm256_shuffle_ps(t0, t2, 0xEE);
    const __m256 p10 = _mm256_shuffle_ps(t1, t3, 0x44), p11 = _mm256_shuffle_ps(t1, t3, 0xEE);
    const __m256 top = _mm256_fmadd_ps(tx, _mm256_sub_ps(p01, p00), p00);
    const __m256 bottom = _mm256_fmadd_ps(tx, _mm256_sub_ps(p11, p10), p10);
    const __m256 s = _mm256_fmadd_ps(ty, _mm256_sub_ps(bottom, top), top);
    const __m256 w = _mm256_loadu_ps(ref.w + k);
    const __m256 ws = _mm256_mul_ps(w, s);
    s1 = _mm256_add_ps(s1, ws);
    s2 = _mm256_fmadd_ps(ws, s, s2);
    s3 = _mm256_fmadd_ps(_mm256_loadu_ps(ref.a + k), s, s3);
  }
  const float m = HorizontalSum(s1), var = HorizontalSum(s2) - m * m;
  if (!(var > 1e-7f)) return 2.f;
  return std::clamp(1.f - HorizontalSum(s3) / std::sqrt(var), 0.f, 2.f);
}

bool CpuHasAvx2Fma() {
  static const bool yes = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return yes;
}
#endif

}  // namespace

float WindowNccCost(const RefWindowView& ref, const WarpedWindow& hw, const SourcePlane& src) {
#ifdef DAGE_NCC_AVX2
  if (CpuHasAvx2Fma()) return NccAvx2(ref, hw, src);
#endif
  return NccPortable(ref, hw, src);
}

bool WindowNccUsesAvx2() {
#ifdef DAGE_NCC_AVX2
  return CpuHasAvx2Fma();
#else
  return false;
#endif
}

float WindowNccCostPortable(const RefWindowView& ref, const WarpedWindow& hw, const SourcePlane& src) { return NccPortable(ref, hw, src); }

}  // namespace dage
