// PatchMatch's matching cost: bilaterally weighted NCC of a plane hypothesis over the best
// source views, plus (in the geometric pass) the forward-backward reprojection error through the
// sources' depth maps. Header-only: it is the stage's hot loop and is inlined into the
// propagation of patch_match.cc.
#pragma once
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "stages/core/classical/patch_match_internal.h"

namespace dage {

struct GrayImage {
  int w = 0, h = 0;
  std::vector<float> px;
  float At(int x, int y) const { return px[size_t(y) * w + x]; }
  // Bilinear sample; returns false outside the image.
  inline bool Sample(float x, float y, float* out) const {
    if (!(x >= 0.f && y >= 0.f && x <= w - 1.001f && y <= h - 1.001f)) return false;
    const int x0 = int(x), y0 = int(y);
    const float fx = x - x0, fy = y - y0;
    const float* p = &px[size_t(y0) * w + x0];
    *out = (p[0] * (1 - fx) + p[1] * fx) * (1 - fy) + (p[w] * (1 - fx) + p[w + 1] * fx) * fy;
    return true;
  }
};

// A source view relative to the reference camera, with its image (and depth map in the
// geometric pass).
struct SourceGeom {
  Eigen::Matrix3f R;      // relative rotation ref -> src
  Eigen::Vector3f t;      // relative translation ref -> src
  Eigen::Matrix3f Ks, Ks_inv;
  const GrayImage* img;
  const DepthNormalMap* map = nullptr;  // the source's photometric depth map (geometric pass only)
};

class PatchCost {
 public:
  PatchCost(const GrayImage& ref, const View& rv, std::vector<SourceGeom> srcs, const PatchMatchOptions& o)
      : ref_(ref), srcs_(std::move(srcs)), o_(o) {
    W_ = ref.w;
    H_ = ref.h;
    for (int dy = -o.window_radius; dy <= o.window_radius; dy += o.window_step)
      for (int dx = -o.window_radius; dx <= o.window_radius; dx += o.window_step) offsets_.emplace_back(dx, dy);
    Kinv_ = rv.Kinv.cast<float>();
    K_ = rv.K.cast<float>();
  }

  void SetGeometric(bool on) { geometric_ = on; }
  // The reference window's bilateral weights, once per frame.
  void Prepare() {
    if (weights_.empty()) PrecomputeWeights();
  }
  // Pixels whose window has (almost) no intensity variation: NCC says nothing there.
  bool Textureless(size_t i) const { return textureless_[i] != 0; }

  // Forward-backward reprojection error (pixels, capped) of the reference point X through the
  // source's depth map.
  float GeometricError(const SourceGeom& s, const Eigen::Vector3f& X, int x, int y) const {
    const float cap = float(o_.geom_max_cost_px);
    const Eigen::Vector3f xs = s.R * X + s.t;
    if (xs.z() <= 1e-6f) return cap;
    const Eigen::Vector3f ps = s.Ks * xs;
    const int us = int(std::lround(ps.x() / ps.z())), vs = int(std::lround(ps.y() / ps.z()));
    const DepthNormalMap& m = *s.map;
    if (us < 0 || vs < 0 || us >= m.width || vs >= m.height) return cap;
    const float ds = m.depth[size_t(vs) * m.width + us];
    if (!(ds > 0)) return cap;
    const Eigen::Vector3f back = s.R.transpose() * (s.Ks_inv * Eigen::Vector3f(float(us), float(vs), 1.f) * ds - s.t);
    if (back.z() <= 1e-6f) return cap;
    const Eigen::Vector3f pr = K_ * back;
    return std::min(cap, std::hypot(pr.x() / pr.z() - float(x), pr.y() / pr.z() - float(y)));
  }

  // Per source: 1 - bilaterally weighted NCC (plus, in the geometric pass, geom_weight times the
  // forward-backward error); the cost is the mean over the k best sources and *photo the mean
  // photometric part of those. In the geometric pass a hypothesis whose geometric part alone
  // cannot beat `bound` is rejected before any image is sampled.
  float Cost(int x, int y, float d, const float n[3], float* photo, float bound) const {
    *photo = 2.f;
    if (!(d > 0)) return 1e9f;
    const Eigen::Vector3f ray(Kinv_(0, 0) * x + Kinv_(0, 2), Kinv_(1, 1) * y + Kinv_(1, 2), 1.f);
    const Eigen::Vector3f X = ray * d;
    const Eigen::Vector3f nv(n[0], n[1], n[2]);
    const float q = nv.dot(X);  // plane: n . X = q
    if (std::abs(q) < 1e-9f) return 1e9f;
    const int ns = std::min<int>(int(srcs_.size()), 16);
    const int k_best = std::min(ns, std::max(1, o_.top_k_sources));
    float geo[16] = {0};
    if (geometric_) {
      float sorted[16];
      for (int s = 0; s < ns; ++s) sorted[s] = geo[s] = float(o_.geom_weight) * GeometricError(srcs_[s], X, x, y);
      std::sort(sorted, sorted + ns);
      float lb = 0;
      for (int a = 0; a < k_best; ++a) lb += sorted[a];
      if (lb / k_best >= bound) return 1e9f;
    }
    const size_t i = size_t(y) * W_ + x, K = offsets_.size();
    const float* w = &weights_[i * K];
    std::pair<float, float> costs[16];  // (total, photometric)
    for (int si = 0; si < ns; ++si) {
      const SourceGeom& s = srcs_[si];
      const Eigen::Matrix3f H = s.Ks * (s.R + s.t * nv.transpose() / q) * Kinv_;
      const Eigen::Vector3f base = H * Eigen::Vector3f(float(x), float(y), 1.f);
      const Eigen::Vector3f cx = H.col(0), cy = H.col(1);
      float sw = 0, sr = 0, ss = 0, srr = 0, sss = 0, srs = 0;
      int valid = 0;
      for (size_t k = 0; k < K; ++k) {
        const int dx = offsets_[k].first, dy = offsets_[k].second;
        const int xx = x + dx, yy = y + dy;
        if (xx < 0 || yy < 0 || xx >= W_ || yy >= H_) continue;
        const Eigen::Vector3f p = base + cx * float(dx) + cy * float(dy);
        if (p.z() <= 1e-6f) continue;
        float sv;
        const float iz = 1.f / p.z();  // one division per sample (this loop is the stage's hot spot)
        if (!s.img->Sample(p.x() * iz, p.y() * iz, &sv)) continue;
        const float rv = ref_.At(xx, yy), wk = w[k];
        sw += wk; sr += wk * rv; ss += wk * sv; srr += wk * rv * rv; sss += wk * sv * sv; srs += wk * rv * sv;
        ++valid;
      }
      float c = 2.f;
      if (valid * 2 > int(K) && sw > 0) {
        const float mr = sr / sw, ms = ss / sw;
        const float vr = srr / sw - mr * mr, vs = sss / sw - ms * ms, cov = srs / sw - mr * ms;
        if (vr > 1e-7f && vs > 1e-7f) c = 1.f - cov / std::sqrt(vr * vs);
      }
      c = std::clamp(c, 0.f, 2.f);
      costs[si] = {c + geo[si], c};
    }
    if (ns == 0) return 1e9f;
    std::sort(costs, costs + ns);
    float sum = 0, psum = 0;
    for (int a = 0; a < k_best; ++a) {
      sum += costs[a].first;
      psum += costs[a].second;
    }
    *photo = psum / k_best;
    return sum / k_best;
  }


 private:
  void PrecomputeWeights() {
    const size_t N = size_t(W_) * H_, K = offsets_.size();
    weights_.assign(N * K, 0.f);
    textureless_.assign(N, 0);
    const float inv_sc = 1.f / float(o_.sigma_color), inv_ss = 1.f / float(o_.sigma_spatial);
#pragma omp parallel for schedule(static)
    for (int y = 0; y < H_; ++y)
      for (int x = 0; x < W_; ++x) {
        const size_t i = size_t(y) * W_ + x;
        const float c = ref_.At(x, y);
        double sw = 0, s1 = 0, s2 = 0;
        for (size_t k = 0; k < K; ++k) {
          const int xx = std::clamp(x + offsets_[k].first, 0, W_ - 1), yy = std::clamp(y + offsets_[k].second, 0, H_ - 1);
          const float v = ref_.At(xx, yy);
          const float dsp = std::sqrt(float(offsets_[k].first * offsets_[k].first + offsets_[k].second * offsets_[k].second));
          const float w = std::exp(-std::abs(v - c) * inv_sc - dsp * inv_ss);
          weights_[i * K + k] = w;
          sw += w; s1 += w * v; s2 += w * v * v;
        }
        const double var = s2 / sw - (s1 / sw) * (s1 / sw);
        textureless_[i] = var < 1e-5;  // intensity std below ~0.003: NCC is meaningless
      }
  }


  const GrayImage& ref_;
  std::vector<SourceGeom> srcs_;
  const PatchMatchOptions& o_;
  int W_ = 0, H_ = 0;
  Eigen::Matrix3f Kinv_, K_;
  bool geometric_ = false;
  std::vector<std::pair<int, int>> offsets_;
  std::vector<float> weights_;
  std::vector<char> textureless_;
};

}  // namespace dage
