// PatchMatch's matching cost: bilaterally weighted NCC of a plane hypothesis over the best
// source views, plus (in the geometric pass) the forward-backward reprojection error through the
// sources' depth maps. Header-only: it is the stage's hot loop and is inlined into the
// propagation of patch_match.cc.
#pragma once
#include <Eigen/Core>
#include <Eigen/StdVector>
#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cmath>
#include <utility>
#include <vector>

#include "stages/core/classical/patch_match_internal.h"
#include "stages/core/classical/patch_match_ncc.h"

namespace dage {

// A grey image in [0, 1]: the plane itself (the reference window reads it) and its bilinear
// taps per pixel (source sampling, see SourcePlane).
struct GrayImage {
  int w = 0, h = 0;
  std::vector<float> px;  // w x h
  std::vector<float, Eigen::aligned_allocator<float>> quad;  // 4 x w x h
  float At(int x, int y) const { return px[size_t(y) * w + x]; }
  SourcePlane Plane() const { return SourcePlane{w, h, quad.data()}; }
  // From a CV_32F image (copied).
  static GrayImage FromMat(const float* data, int w, int h) {
    GrayImage g;
    g.w = w;
    g.h = h;
    g.px.assign(data, data + size_t(w) * h);
    g.quad.resize(4 * size_t(w) * h);
    for (int y = 0; y < h; ++y) {
      const float* r0 = data + size_t(y) * w;
      const float* r1 = data + size_t(std::min(y + 1, h - 1)) * w;
      float* q = &g.quad[4 * size_t(y) * w];
      for (int x = 0; x < w; ++x, q += 4) {
        const int x1 = std::min(x + 1, w - 1);
        q[0] = r0[x]; q[1] = r0[x1]; q[2] = r1[x]; q[3] = r1[x1];
      }
    }
    return g;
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
  // The plane-induced homography H = Ks (R + t n^T / q) Kr^-1 = A + b m^T with A = Ks R Kr^-1,
  // b = Ks t and m = Kr^-T n / q: A and b per source, once (PatchCost fills them).
  Eigen::Matrix3f A;
  Eigen::Vector3f b;
};

class PatchCost {
 public:
  PatchCost(const GrayImage& ref, const View& rv, std::vector<SourceGeom> srcs, const PatchMatchOptions& o)
      : ref_(ref), srcs_(std::move(srcs)), o_(o) {
    W_ = ref.w;
    H_ = ref.h;
    for (int dy = -o.window_radius; dy <= o.window_radius; dy += o.window_step)
      for (int dx = -o.window_radius; dx <= o.window_radius; dx += o.window_step) offsets_.emplace_back(dx, dy);
    // Padded to whole SIMD lanes with zero-weight samples at the centre.
    lanes_ = int((offsets_.size() + kNccLanes - 1) / kNccLanes) * kNccLanes;
    for (const auto& [dx, dy] : offsets_) {
      off_x_.push_back(float(dx));
      off_y_.push_back(float(dy));
    }
    off_x_.resize(lanes_, 0.f);
    off_y_.resize(lanes_, 0.f);
    radius_ = float(o.window_radius);
    for (const auto& [dx, dy] : offsets_) spatial_.push_back(std::sqrt(float(dx * dx + dy * dy)));
    Kinv_ = rv.Kinv.cast<float>();
    K_ = rv.K.cast<float>();
    for (auto& src : srcs_) {
      src.A = src.Ks * src.R * Kinv_;
      src.b = src.Ks * src.t;
    }
  }

  void SetGeometric(bool on) { geometric_ = on; }
  // The reference window's bilateral weights, once per frame.
  void Prepare() {
    if (textureless_.empty()) PrecomputeWeights();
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
  // photometric part of those. In the geometric pass a hypothesis is rejected (1e9) as soon as a
  // lower bound of its cost cannot beat `bound`, often before any image is sampled.
  float Cost(int x, int y, float d, const float n[3], float* photo, float bound) const {
    *photo = 2.f;
    if (!(d > 0)) return 1e9f;
    const Eigen::Vector3f ray(Kinv_(0, 0) * x + Kinv_(0, 2), Kinv_(1, 1) * y + Kinv_(1, 2), 1.f);
    const Eigen::Vector3f X = ray * d;
    const Eigen::Vector3f nv(n[0], n[1], n[2]);
    const float q = nv.dot(X);  // plane: n . X = q
    if (std::abs(q) < 1e-9f) return 1e9f;
    const Eigen::Vector3f m = Kinv_.transpose() * nv / q;
    const int ns = std::min<int>(int(srcs_.size()), 16);
    const int k_best = std::min(ns, std::max(1, o_.top_k_sources));
    if (ns == 0) return 1e9f;
    // Sources in order of their geometric part (all 0 in the photometric pass). A source whose
    // geometric part alone is no better than the k-th best total so far cannot enter the k best
    // (its NCC part is >= 0), nor can any after it: the loop stops there without sampling it.
    float geo[16] = {0};
    int order[16];
    for (int s = 0; s < ns; ++s) order[s] = s;
    if (geometric_) {
      for (int s = 0; s < ns; ++s) geo[s] = float(o_.geom_weight) * GeometricError(srcs_[s], X, x, y);
      std::sort(order, order + ns, [&](int a, int b) { return geo[a] < geo[b]; });
      float lb = 0;
      for (int a = 0; a < k_best; ++a) lb += geo[order[a]];
      if (lb / k_best >= bound) return 1e9f;
    }
    const RefWindowView win = WindowAt(x, y);
    std::pair<float, float> best[16];  // (total, photometric), ascending, the first `kept` valid
    int kept = 0;
    for (int a = 0; a < ns; ++a) {
      const int si = order[a];
      if (kept >= k_best && geo[si] >= best[k_best - 1].first) break;
      const SourceGeom& s = srcs_[si];
      const Eigen::Vector3f cx = s.A.col(0) + s.b * m.x(), cy = s.A.col(1) + s.b * m.y();
      const Eigen::Vector3f base = cx * float(x) + cy * float(y) + s.A.col(2) + s.b * m.z();
      const float c = WindowInside(base, cx, cy, s.img->w, s.img->h)
                          ? WindowNccCost(win, WarpedWindow{base.x(), base.y(), base.z(), cx.x(), cx.y(), cx.z(), cy.x(), cy.y(), cy.z()},
                                          s.img->Plane())
                          : 2.f;
      // Insertion into the sorted list of totals.
      const std::pair<float, float> e{c + geo[si], c};
      int at = kept++;
      while (at > 0 && e < best[at - 1]) {
        best[at] = best[at - 1];
        --at;
      }
      best[at] = e;
      // A lower bound of the final cost: every one of the k slots can still drop to the next
      // source's geometric part, no lower. When even that cannot beat `bound`, stop.
      if (geometric_ && a + 1 < ns) {
        const float next = geo[order[a + 1]];
        float lb = 0;
        for (int j = 0; j < k_best; ++j) lb += j < kept ? std::min(best[j].first, next) : next;
        if (lb / k_best >= bound) return 1e9f;
      }
    }
    float sum = 0, psum = 0;
    for (int a = 0; a < k_best; ++a) {
      sum += best[a].first;
      psum += best[a].second;
    }
    *photo = psum / k_best;
    return sum / k_best;
  }


 private:
  static uint64_t NextId() {
    static std::atomic<uint64_t> next{1};
    return next++;
  }

  // The window's centre lands inside the source image and all of it in front of the camera (the
  // depth is linear across the window, so its four corners decide).
  bool WindowInside(const Eigen::Vector3f& b, const Eigen::Vector3f& ex, const Eigen::Vector3f& ey, int w, int h) const {
    const float r = radius_;
    if (b.z() <= 1e-6f) return false;
    for (float sx : {-r, r})
      for (float sy : {-r, r})
        if (b.z() + sx * ex.z() + sy * ey.z() <= 1e-6f) return false;
    const float u = b.x() / b.z(), v = b.y() / b.z();
    return u >= 0.f && v >= 0.f && u <= float(w - 1) && v <= float(h - 1);
  }

  // The reference window of pixel (x, y): normalised bilateral weights (zero outside the image)
  // and the centred, scaled values a_k = w_k (r_k - mean) / std (zero when the window is flat).
  // Returns the window's intensity variance.
  double ComputeWindow(int x, int y, float* w, float* a) const {
    const size_t K = offsets_.size();
    std::fill(w, w + lanes_, 0.f);
    std::fill(a, a + lanes_, 0.f);
    const float inv_sc = 1.f / float(o_.sigma_color), inv_ss = 1.f / float(o_.sigma_spatial);
    const float c = ref_.At(x, y);
    double sw = 0, s1 = 0, s2 = 0;
    for (size_t k = 0; k < K; ++k) {
      const int xx = x + offsets_[k].first, yy = y + offsets_[k].second;
      if (xx < 0 || yy < 0 || xx >= W_ || yy >= H_) continue;
      const float v = ref_.At(xx, yy);
      w[k] = std::exp(-std::abs(v - c) * inv_sc - spatial_[k] * inv_ss);
      sw += w[k]; s1 += w[k] * v; s2 += w[k] * v * v;
    }
    const double mean = s1 / sw, var = s2 / sw - mean * mean;
    const double inv_std = var > 1e-12 ? 1.0 / std::sqrt(var) : 0.0;
    for (size_t k = 0; k < K; ++k) {
      if (w[k] == 0.f) continue;
      w[k] = float(w[k] / sw);
      a[k] = float(w[k] * (ref_.At(x + offsets_[k].first, y + offsets_[k].second) - mean) * inv_std);
    }
    return var;
  }

  // The window of the pixel being updated, per thread: every hypothesis of one pixel (about ten
  // per iteration) reuses it, and nothing per pixel is stored for the whole image.
  RefWindowView WindowAt(int x, int y) const {
    struct Cache {
      uint64_t owner = 0;
      int x = -1, y = -1;
      std::vector<float> w, a;
    };
    static thread_local Cache cache;
    if (cache.owner != id_ || cache.x != x || cache.y != y) {
      cache.w.resize(lanes_);
      cache.a.resize(lanes_);
      ComputeWindow(x, y, cache.w.data(), cache.a.data());
      cache.owner = id_;
      cache.x = x;
      cache.y = y;
    }
    return RefWindowView{lanes_, off_x_.data(), off_y_.data(), cache.w.data(), cache.a.data()};
  }

  // Pixels whose window has almost no intensity variation (std below ~0.003): NCC is meaningless.
  void PrecomputeWeights() {
    textureless_.assign(size_t(W_) * H_, 0);
#pragma omp parallel
    {
      std::vector<float> w(lanes_), a(lanes_);
#pragma omp for schedule(static)
      for (int y = 0; y < H_; ++y)
        for (int x = 0; x < W_; ++x) textureless_[size_t(y) * W_ + x] = ComputeWindow(x, y, w.data(), a.data()) < 1e-5;
    }
  }

  const GrayImage& ref_;
  std::vector<SourceGeom> srcs_;
  const PatchMatchOptions& o_;
  int W_ = 0, H_ = 0;
  Eigen::Matrix3f Kinv_, K_;
  bool geometric_ = false;
  std::vector<std::pair<int, int>> offsets_;
  int lanes_ = 0;                      // samples per window, padded to kNccLanes
  float radius_ = 0;
  std::vector<float> off_x_, off_y_;   // lanes_ offsets
  std::vector<float> spatial_;         // per window sample: distance to the centre, px
  uint64_t id_ = NextId();             // tells this instance's cached window from another's
  std::vector<char> textureless_;
};

}  // namespace dage
