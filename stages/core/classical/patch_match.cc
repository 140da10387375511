#include "stages/core/classical/patch_match.h"

#include <omp.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <opencv2/imgproc.hpp>

#include "base/progress.h"

namespace dage {
namespace {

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

// Counter-based random numbers: the same for a pixel, iteration and seed whatever the thread.
inline uint32_t Mix(uint32_t a, uint32_t b, uint32_t c) {
  uint32_t h = a * 0x9E3779B1u ^ (b + 0x7F4A7C15u) * 0x85EBCA77u ^ (c + 0x165667B1u) * 0xC2B2AE3Du;
  h ^= h >> 15; h *= 0x2C1B3C6Du; h ^= h >> 12; h *= 0x297A2D39u; h ^= h >> 15;
  return h;
}
inline float Uniform01(uint32_t a, uint32_t b, uint32_t c) { return (Mix(a, b, c) >> 8) * (1.0f / 16777216.0f); }

struct View {
  Eigen::Matrix3d K, Kinv, R;  // R, t: world-to-camera
  Eigen::Vector3d t;
};

struct SourceGeom {
  Eigen::Matrix3f R;      // relative rotation ref -> src
  Eigen::Vector3f t;      // relative translation ref -> src
  Eigen::Matrix3f Ks, Ks_inv;
  const GrayImage* img;
  const DepthNormalMap* map = nullptr;  // the source's photometric depth map (geometric pass only)
};

// A sparse point seen by the reference frame, at depth-map resolution: pixel and depth.
struct SparseSeed {
  int x, y;
  float depth;
};

// PatchMatch over one reference frame. The photometric pass starts from random planes (plus the
// sparse points the frame sees); the geometric pass (COLMAP's geom_consistency) starts from the
// frame's photometric map and adds, per source, the forward-backward reprojection error through
// that source's photometric depth map, so independent errors of single views cannot agree.
class PatchMatcher {
 public:
  PatchMatcher(const GrayImage& ref, const View& rv, std::vector<SourceGeom> srcs, float dmin, float dmax, const PatchMatchOptions& o,
               uint32_t seed)
      : ref_(ref), rv_(rv), srcs_(std::move(srcs)), dmin_(dmin), dmax_(dmax), o_(o), seed_(seed) {
    W_ = ref.w;
    H_ = ref.h;
    for (int dy = -o.window_radius; dy <= o.window_radius; dy += o.window_step)
      for (int dx = -o.window_radius; dx <= o.window_radius; dx += o.window_step) offsets_.emplace_back(dx, dy);
    Kinv_ = rv.Kinv.cast<float>();
    K_ = rv.K.cast<float>();
  }

  // Photometric pass.
  DepthNormalMap Run(const std::vector<SparseSeed>& seeds) {
    geometric_ = false;
    const size_t N = size_t(W_) * H_;
    Allocate(N);
#pragma omp parallel for schedule(dynamic, 8)
    for (int y = 0; y < H_; ++y)
      for (int x = 0; x < W_; ++x) {
        const size_t i = size_t(y) * W_ + x;
        float n[3];
        RandomHypothesis(x, y, 0, depth_[i], n);
        std::copy(n, n + 3, &normal_[3 * i]);
        cost_[i] = Cost(x, y, depth_[i], n, &photo_[i], 2.f);
      }
    // Sparse points: a fronto-parallel plane at the point's depth, kept where it scores better
    // than the random start; propagation spreads it to its neighbours.
    for (const auto& sd : seeds) {
      if (sd.x < 0 || sd.y < 0 || sd.x >= W_ || sd.y >= H_ || !(sd.depth > 0)) continue;
      const size_t i = size_t(sd.y) * W_ + sd.x;
      float n[3] = {0.f, 0.f, -1.f};
      FaceCamera(sd.x, sd.y, n);
      Try(sd.x, sd.y, i, sd.depth, n);
    }
    for (int it = 0; it < o_.iterations; ++it) Iterate(it, it);
    return Result();
  }

  // Geometric pass from the reference frame's photometric map; the sources must carry theirs.
  DepthNormalMap RunGeometric(const DepthNormalMap& init) {
    geometric_ = true;
    const size_t N = size_t(W_) * H_;
    Allocate(N);
#pragma omp parallel for schedule(dynamic, 8)
    for (int y = 0; y < H_; ++y)
      for (int x = 0; x < W_; ++x) {
        const size_t i = size_t(y) * W_ + x;
        float n[3];
        if (init.depth[i] > 0) {
          depth_[i] = init.depth[i];
          std::copy(&init.normal[3 * i], &init.normal[3 * i] + 3, n);
        } else {
          RandomHypothesis(x, y, 0, depth_[i], n);
        }
        std::copy(n, n + 3, &normal_[3 * i]);
        cost_[i] = Cost(x, y, depth_[i], n, &photo_[i], 1e9f);
      }
    // Refinement ranges continue from where the photometric pass left off.
    for (int it = 0; it < o_.geom_iterations; ++it) Iterate(it, o_.iterations + it);
    return Result();
  }

 private:
  void Allocate(size_t N) {
    depth_.assign(N, 0.f);
    normal_.assign(3 * N, 0.f);
    cost_.assign(N, 2.f);
    photo_.assign(N, 2.f);
    if (weights_.empty()) PrecomputeWeights();
  }

  void Iterate(int it, int refinement_step) {
    for (int color = 0; color < 2; ++color) {
#pragma omp parallel for schedule(dynamic, 8)
      for (int y = 0; y < H_; ++y)
        for (int x = (y + color) % 2; x < W_; x += 2) Update(x, y, it, refinement_step);
    }
  }

  DepthNormalMap Result() const {
    DepthNormalMap m;
    m.width = W_;
    m.height = H_;
    m.depth = depth_;
    m.normal = normal_;
    m.cost = photo_;  // the photometric part: what the cost threshold and confidence use
    for (size_t i = 0; i < depth_.size(); ++i)
      if (photo_[i] > o_.ncc_cost_max || textureless_[i]) m.depth[i] = 0.f;
    return m;
  }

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

  void RandomHypothesis(int x, int y, uint32_t salt, float& d, float n[3]) const {
    const uint32_t pix = uint32_t(y) * uint32_t(W_) + uint32_t(x);
    const float u = Uniform01(seed_, pix, salt * 4 + 0);
    const float inv = 1.f / dmax_ + u * (1.f / dmin_ - 1.f / dmax_);  // uniform in inverse depth
    d = 1.f / inv;
    RandomNormal(x, y, salt, n);
  }

  void RandomNormal(int x, int y, uint32_t salt, float n[3]) const {
    const uint32_t pix = uint32_t(y) * uint32_t(W_) + uint32_t(x);
    const float a = Uniform01(seed_, pix, salt * 4 + 1) * 2.f - 1.f;
    const float b = Uniform01(seed_, pix, salt * 4 + 2) * 2.f * float(M_PI);
    const float s = std::sqrt(std::max(0.f, 1 - a * a));
    n[0] = s * std::cos(b); n[1] = s * std::sin(b); n[2] = a;
    FaceCamera(x, y, n);
  }

  void FaceCamera(int x, int y, float n[3]) const {
    const float rx = Kinv_(0, 0) * x + Kinv_(0, 2), ry = Kinv_(1, 1) * y + Kinv_(1, 2);
    float dot = n[0] * rx + n[1] * ry + n[2];
    if (dot > 0) { n[0] = -n[0]; n[1] = -n[1]; n[2] = -n[2]; dot = -dot; }
    // Keep planes from turning edge-on (at most ~80 deg from the viewing ray).
    const float rl = std::sqrt(rx * rx + ry * ry + 1);
    if (-dot / rl < 0.17f) {
      n[0] = n[0] * 0.5f - rx / rl * 0.5f;
      n[1] = n[1] * 0.5f - ry / rl * 0.5f;
      n[2] = n[2] * 0.5f - 1.f / rl * 0.5f;
      const float l = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
      n[0] /= l; n[1] /= l; n[2] /= l;
    }
  }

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

  void Try(int x, int y, size_t i, float d, const float n[3]) {
    float photo;
    const float c = Cost(x, y, d, n, &photo, cost_[i]);
    if (c < cost_[i]) {
      cost_[i] = c;
      photo_[i] = photo;
      depth_[i] = d;
      normal_[3 * i] = n[0]; normal_[3 * i + 1] = n[1]; normal_[3 * i + 2] = n[2];
    }
  }

  // Depth at (x, y) of the plane through neighbour j's hypothesis.
  float PlaneDepthAt(int x, int y, size_t j, int xj, int yj) const {
    const float* n = &normal_[3 * j];
    const Eigen::Vector3f rj(Kinv_(0, 0) * xj + Kinv_(0, 2), Kinv_(1, 1) * yj + Kinv_(1, 2), 1.f);
    const float q = depth_[j] * (n[0] * rj.x() + n[1] * rj.y() + n[2]);
    const Eigen::Vector3f r(Kinv_(0, 0) * x + Kinv_(0, 2), Kinv_(1, 1) * y + Kinv_(1, 2), 1.f);
    const float den = n[0] * r.x() + n[1] * r.y() + n[2];
    if (std::abs(den) < 1e-6f) return -1.f;
    return q / den;
  }

  void Update(int x, int y, int it, int refinement_step) {
    const size_t i = size_t(y) * W_ + x;
    static const int nb[8][2] = {{-1, 0}, {1, 0}, {0, -1}, {0, 1}, {-5, 0}, {5, 0}, {0, -5}, {0, 5}};
    for (const auto& o : nb) {
      const int xj = x + o[0], yj = y + o[1];
      if (xj < 0 || yj < 0 || xj >= W_ || yj >= H_) continue;
      const size_t j = size_t(yj) * W_ + xj;
      if (!(depth_[j] > 0)) continue;
      const float d = PlaneDepthAt(x, y, j, xj, yj);
      if (d < dmin_ * 0.5f || d > dmax_ * 2.f) continue;
      float n[3] = {normal_[3 * j], normal_[3 * j + 1], normal_[3 * j + 2]};
      // Once a plane has spread, most neighbours offer this pixel's own hypothesis again:
      // scoring it twice changes nothing (and costs a full evaluation).
      if (n[0] == normal_[3 * i] && n[1] == normal_[3 * i + 1] && n[2] == normal_[3 * i + 2] && std::abs(d - depth_[i]) <= 1e-5f * depth_[i])
        continue;
      Try(x, y, i, d, n);
    }
    // Random refinement with a range that shrinks every iteration.
    const float range = std::pow(0.5f, float(refinement_step + 1));
    const uint32_t salt = 100 + uint32_t(refinement_step);
    const uint32_t pix = uint32_t(y) * uint32_t(W_) + uint32_t(x);
    float n_rand[3];
    RandomNormal(x, y, salt, n_rand);
    const float* n_cur = &normal_[3 * i];
    float n_pert[3] = {n_cur[0] + range * n_rand[0], n_cur[1] + range * n_rand[1], n_cur[2] + range * n_rand[2]};
    const float l = std::sqrt(n_pert[0] * n_pert[0] + n_pert[1] * n_pert[1] + n_pert[2] * n_pert[2]);
    for (float& v : n_pert) v /= l;
    FaceCamera(x, y, n_pert);
    const float u = Uniform01(seed_, pix, salt * 4 + 3) * 2.f - 1.f;
    const float d_pert = depth_[i] * (1.f + 0.5f * range * u);
    float n_keep[3] = {n_cur[0], n_cur[1], n_cur[2]};
    Try(x, y, i, d_pert, n_keep);
    Try(x, y, i, depth_[i], n_pert);
    if (it == 0 && !geometric_) {
      float d_new, n_new[3];
      RandomHypothesis(x, y, salt + 50, d_new, n_new);
      Try(x, y, i, d_new, n_new);
    }
  }

  const GrayImage& ref_;
  View rv_;
  std::vector<SourceGeom> srcs_;
  float dmin_, dmax_;
  const PatchMatchOptions& o_;
  uint32_t seed_;
  int W_ = 0, H_ = 0;
  Eigen::Matrix3f Kinv_, K_;
  bool geometric_ = false;
  std::vector<std::pair<int, int>> offsets_;
  std::vector<float> weights_;
  std::vector<char> textureless_;
  std::vector<float> depth_, normal_, cost_, photo_;
};

View MakeView(const FramePrediction& f, const Intrinsics& in) {
  View v;
  v.K = in.K();
  v.Kinv = v.K.inverse();
  v.R = f.pose.RotationWorldToCamera();
  v.t = f.pose.TranslationWorldToCamera();
  return v;
}

}  // namespace

// Drops connected regions of the depth map (4-neighbours whose depths agree within rel) smaller
// than max_area pixels: a wrong depth rarely agrees with its neighbours over a large area, so
// isolated islands are mostly errors (the speckle filter of stereo matchers, e.g. OpenCV's SGBM).
void RemoveDepthSpeckles(cv::Mat& points, cv::Mat& confidence, int max_area, double rel) {
  const int W = points.cols, H = points.rows;
  std::vector<char> seen(size_t(W) * H, 0);
  std::vector<int> stack, region;
  auto valid = [&](int q) { return confidence.at<float>(q / W, q % W) > 0; };
  for (int start = 0; start < W * H; ++start) {
    if (seen[start] || !valid(start)) continue;
    region.clear();
    stack.assign(1, start);
    seen[start] = 1;
    while (!stack.empty()) {
      const int q = stack.back();
      stack.pop_back();
      region.push_back(q);
      const int x = q % W, y = q / W;
      const float z = points.at<cv::Vec3f>(y, x)[2];
      const int nx[4] = {x - 1, x + 1, x, x}, ny[4] = {y, y, y - 1, y + 1};
      for (int k = 0; k < 4; ++k) {
        if (nx[k] < 0 || ny[k] < 0 || nx[k] >= W || ny[k] >= H) continue;
        const int r = ny[k] * W + nx[k];
        if (seen[r] || !valid(r) || std::abs(points.at<cv::Vec3f>(ny[k], nx[k])[2] - z) > rel * z) continue;
        seen[r] = 1;
        stack.push_back(r);
      }
    }
    if (int(region.size()) >= max_area) continue;
    for (int q : region) {
      confidence.at<float>(q / W, q % W) = 0.f;
      points.at<cv::Vec3f>(q / W, q % W) = cv::Vec3f::all(std::numeric_limits<float>::quiet_NaN());
    }
  }
}

std::vector<int> SelectSourceFrames(const Prediction& pred, int ref, int k, double min_angle_deg) {
  const int n = int(pred.frames.size());
  std::vector<double> score(n, 0.0);
  const Eigen::Vector3d cr = pred.frames[ref].pose.Centre();
  bool any = false;
  for (const auto& sp : pred.sparse.points) {
    bool sees = false;
    for (const auto& te : sp.track) sees |= te.frame == ref;
    if (!sees) continue;
    const Eigen::Vector3d a = (sp.xyz - cr).normalized();
    for (const auto& te : sp.track) {
      if (te.frame == ref || !pred.frames[te.frame].registered) continue;
      const Eigen::Vector3d b = (sp.xyz - pred.frames[te.frame].pose.Centre()).normalized();
      const double ang = std::acos(std::clamp(a.dot(b), -1.0, 1.0)) * 180.0 / M_PI;
      // Prefer 5-40 degree baselines: small angles give poor depth, large ones poor matching.
      const double w = ang < min_angle_deg ? 0.0 : ang < 5 ? ang / 5 : ang < 40 ? 1.0 : std::max(0.0, 1.0 - (ang - 40) / 30);
      score[te.frame] += w;
      any = true;
    }
  }
  if (!any) {
    for (int j = 0; j < n; ++j) {
      if (j == ref || !pred.frames[j].registered) continue;
      const double dist = (pred.frames[j].pose.Centre() - cr).norm();
      const double dirdot = pred.frames[j].pose.R.col(2).dot(pred.frames[ref].pose.R.col(2));
      score[j] = dirdot > 0.3 ? dirdot / (1e-6 + dist) : 0.0;
    }
  }
  std::vector<std::pair<double, int>> order;
  for (int j = 0; j < n; ++j)
    if (j != ref && score[j] > 0) order.emplace_back(-score[j], j);
  std::sort(order.begin(), order.end());
  std::vector<int> out;
  for (int q = 0; q < std::min<int>(k, order.size()); ++q) out.push_back(order[q].second);
  return out;
}

void RunPatchMatch(const std::vector<Frame>& frames, const PatchMatchOptions& opt, Prediction& pred) {
  const int n = int(frames.size());
  std::vector<GrayImage> gray(n);
  std::vector<Intrinsics> intr(n);
  for (int i = 0; i < n; ++i) {
    if (!pred.frames[i].registered) continue;
    const Intrinsics& full = pred.frames[i].intrinsics;
    double s = opt.scale;
    const int side = std::max(full.width, full.height);
    if (side * s > opt.max_side) s = double(opt.max_side) / side;
    const int w = std::max(8, int(std::lround(full.width * s))), h = std::max(8, int(std::lround(full.height * s)));
    intr[i] = full.Rescaled(w, h);
    cv::Mat g, gf;
    cv::cvtColor(frames[i].image, g, cv::COLOR_RGB2GRAY);
    if (g.cols != w || g.rows != h) cv::resize(g, g, cv::Size(w, h), 0, 0, cv::INTER_AREA);
    g.convertTo(gf, CV_32F, 1.0 / 255.0);
    gray[i].w = w;
    gray[i].h = h;
    gray[i].px.assign(gf.begin<float>(), gf.end<float>());
  }
  // Per reference frame: sources, depth range (from the sparse points it sees; fallback: source
  // baselines) and the sparse points as seeds.
  struct RefSetup {
    std::vector<int> srcs;
    float dmin = 0, dmax = 0;
    std::vector<SparseSeed> seeds;
  };
  std::vector<RefSetup> setup(n);
  for (int r = 0; r < n; ++r) {
    if (!pred.frames[r].registered) continue;
    RefSetup& su = setup[r];
    su.srcs = SelectSourceFrames(pred, r, opt.num_sources, opt.min_tri_angle_deg);
    if (su.srcs.empty()) {
      spdlog::warn("mvs: frame '{}' has no source frames; no depth", pred.frames[r].name);
      continue;
    }
    const View rv = MakeView(pred.frames[r], intr[r]);
    std::vector<float> z;
    for (const auto& sp : pred.sparse.points)
      for (const auto& te : sp.track)
        if (te.frame == r) {
          const Eigen::Vector3d xc = rv.R * sp.xyz + rv.t;
          if (xc.z() <= 0) continue;
          z.push_back(float(xc.z()));
          const Eigen::Vector3d p = rv.K * xc;
          su.seeds.push_back({int(std::lround(p.x() / p.z())), int(std::lround(p.y() / p.z())), float(xc.z())});
        }
    if (z.size() >= 10) {
      std::sort(z.begin(), z.end());
      su.dmin = std::max(1e-6f, z[z.size() / 100] * 0.6f);
      su.dmax = z[z.size() - 1 - z.size() / 100] * 1.6f;
    } else {
      const float base = float((pred.frames[su.srcs[0]].pose.Centre() - pred.frames[r].pose.Centre()).norm());
      su.dmin = base * 0.5f;
      su.dmax = base * 50.f;
    }
  }
  auto make_matcher = [&](int r, const std::vector<DepthNormalMap>* source_maps) {
    const View rv = MakeView(pred.frames[r], intr[r]);
    std::vector<SourceGeom> sg;
    for (int s : setup[r].srcs) {
      const View sv = MakeView(pred.frames[s], intr[s]);
      SourceGeom g;
      const Eigen::Matrix3d Rrel = sv.R * rv.R.transpose();
      const Eigen::Vector3d trel = sv.t - Rrel * rv.t;
      g.R = Rrel.cast<float>();
      g.t = trel.cast<float>();
      g.Ks = sv.K.cast<float>();
      g.Ks_inv = sv.Kinv.cast<float>();
      g.img = &gray[s];
      if (source_maps) g.map = &(*source_maps)[s];
      sg.push_back(g);
    }
    return PatchMatcher(gray[r], rv, sg, setup[r].dmin, setup[r].dmax, opt, opt.seed * 7919u + uint32_t(r));
  };

  const bool geometric = opt.geom_iterations > 0;
  std::vector<DepthNormalMap> photo(n), maps(n);
  Progress prog("mvs", pred.NumRegistered() * (geometric ? 2 : 1));
  for (int r = 0; r < n; ++r) {
    if (!pred.frames[r].registered) continue;
    Progress::ThrowIfInterrupted("PatchMatch stereo (frame " + pred.frames[r].name + ")");
    if (!setup[r].srcs.empty()) {
      photo[r] = make_matcher(r, nullptr).Run(setup[r].seeds);
      photo[r].sources = setup[r].srcs;
    }
    prog.Tick();
  }
  if (geometric) {
    for (int r = 0; r < n; ++r) {
      if (!pred.frames[r].registered) continue;
      Progress::ThrowIfInterrupted("PatchMatch stereo, geometric pass (frame " + pred.frames[r].name + ")");
      if (!photo[r].depth.empty()) {
        maps[r] = make_matcher(r, &photo).RunGeometric(photo[r]);
        maps[r].sources = setup[r].srcs;
      }
      prog.Tick();
    }
    photo.clear();
  } else {
    maps = std::move(photo);
  }
  prog.Done();

  // Geometric consistency: a pixel stays when enough other frames' depths, projected back,
  // land within a pixel-and-depth tolerance of it.
  for (int r = 0; r < n; ++r) {
    auto& fp = pred.frames[r];
    if (!fp.registered) continue;
    const Intrinsics& in = intr[r];
    fp.intrinsics = in;
    fp.points = cv::Mat(in.height, in.width, CV_32FC3, cv::Scalar::all(std::numeric_limits<float>::quiet_NaN()));
    fp.confidence = cv::Mat(in.height, in.width, CV_32F, cv::Scalar(0));
    const DepthNormalMap& m = maps[r];
    if (m.depth.empty()) continue;
    const View rv = MakeView(fp, in);
    std::vector<int> others;
    for (int j = 0; j < n; ++j)
      if (j != r && pred.frames[j].registered && !maps[j].depth.empty()) others.push_back(j);
    std::vector<View> ov;
    for (int j : others) ov.push_back(MakeView(pred.frames[j], intr[j]));
#pragma omp parallel for schedule(dynamic, 8)
    for (int y = 0; y < in.height; ++y)
      for (int x = 0; x < in.width; ++x) {
        const size_t i = size_t(y) * in.width + x;
        const float d = m.depth[i];
        if (!(d > 0)) continue;
        const Eigen::Vector3d Xc = rv.Kinv * Eigen::Vector3d(x, y, 1) * d;
        const Eigen::Vector3d Xw = rv.R.transpose() * (Xc - rv.t);
        int consistent = 0;
        for (size_t q = 0; q < others.size(); ++q) {
          const View& v = ov[q];
          const DepthNormalMap& mj = maps[others[q]];
          const Eigen::Vector3d xs = v.R * Xw + v.t;
          if (xs.z() <= 0) continue;
          const Eigen::Vector3d ps = v.K * xs;
          const int us = int(std::lround(ps.x() / ps.z())), vs = int(std::lround(ps.y() / ps.z()));
          if (us < 0 || vs < 0 || us >= mj.width || vs >= mj.height) continue;
          const float ds = mj.depth[size_t(vs) * mj.width + us];
          if (!(ds > 0)) continue;
          const Eigen::Vector3d Xs = v.Kinv * Eigen::Vector3d(us, vs, 1) * ds;
          const Eigen::Vector3d back = rv.R * (v.R.transpose() * (Xs - v.t)) + rv.t;
          if (back.z() <= 0) continue;
          const Eigen::Vector3d pb = rv.K * back;
          const double reproj = std::hypot(pb.x() / pb.z() - x, pb.y() / pb.z() - y);
          const double rel = std::abs(back.z() - d) / d;
          if (reproj <= opt.geom_max_reproj_px && rel <= opt.geom_max_rel_depth) ++consistent;
        }
        if (consistent < opt.geom_min_consistent) continue;
        fp.points.at<cv::Vec3f>(y, x) = cv::Vec3f(float(Xc.x()), float(Xc.y()), float(Xc.z()));
        // Confidence: photometric agreement times the number of agreeing views.
        fp.confidence.at<float>(y, x) = std::max(0.f, 1.f - m.cost[i]) * float(consistent);
      }
    if (opt.speckle_max_area_px > 0) {
      const int area = std::max(1, int(std::lround(opt.speckle_max_area_px * double(in.width) * in.height / (640.0 * 480.0))));
      RemoveDepthSpeckles(fp.points, fp.confidence, area, opt.speckle_rel_depth);
    }
  }
}

}  // namespace dage
