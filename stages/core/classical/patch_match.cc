#include "stages/core/classical/patch_match.h"

#include <omp.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <opencv2/imgproc.hpp>

#include "base/progress.h"
#include "stages/core/classical/patch_match_cost.h"
#include "stages/core/classical/patch_match_internal.h"

namespace dage {
namespace {

// Counter-based random numbers: the same for a pixel, iteration and seed whatever the thread.
inline uint32_t Mix(uint32_t a, uint32_t b, uint32_t c) {
  uint32_t h = a * 0x9E3779B1u ^ (b + 0x7F4A7C15u) * 0x85EBCA77u ^ (c + 0x165667B1u) * 0xC2B2AE3Du;
  h ^= h >> 15; h *= 0x2C1B3C6Du; h ^= h >> 12; h *= 0x297A2D39u; h ^= h >> 15;
  return h;
}
inline float Uniform01(uint32_t a, uint32_t b, uint32_t c) { return (Mix(a, b, c) >> 8) * (1.0f / 16777216.0f); }

// A sparse point seen by the reference frame, at depth-map resolution: pixel and depth.
struct SparseSeed {
  int x, y;
  float depth;
};

// PatchMatch propagation over one reference frame (the cost is PatchCost's). The photometric
// pass starts from random planes (plus the sparse points the frame sees); the geometric pass (COLMAP's geom_consistency) starts from the
// frame's photometric map and adds, per source, the forward-backward reprojection error through
// that source's photometric depth map, so independent errors of single views cannot agree.
class PatchMatcher {
 public:
  PatchMatcher(const GrayImage& ref, const View& rv, std::vector<SourceGeom> srcs, float dmin, float dmax, const PatchMatchOptions& o,
               uint32_t seed)
      : cost_model_(ref, rv, std::move(srcs), o), rv_(rv), dmin_(dmin), dmax_(dmax), o_(o), seed_(seed) {
    W_ = ref.w;
    H_ = ref.h;
    Kinv_ = rv.Kinv.cast<float>();
  }

  // Photometric pass.
  DepthNormalMap Run(const std::vector<SparseSeed>& seeds) {
    geometric_ = false;
    cost_model_.SetGeometric(false);
    const size_t N = size_t(W_) * H_;
    Allocate(N);
#pragma omp parallel for schedule(dynamic, 8)
    for (int y = 0; y < H_; ++y)
      for (int x = 0; x < W_; ++x) {
        const size_t i = size_t(y) * W_ + x;
        float n[3];
        RandomHypothesis(x, y, 0, depth_[i], n);
        std::copy(n, n + 3, &normal_[3 * i]);
        cost_[i] = cost_model_.Cost(x, y, depth_[i], n, &photo_[i], 2.f);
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
    cost_model_.SetGeometric(true);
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
        cost_[i] = cost_model_.Cost(x, y, depth_[i], n, &photo_[i], 1e9f);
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
    cost_model_.Prepare();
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
      if (photo_[i] > o_.ncc_cost_max || cost_model_.Textureless(i)) m.depth[i] = 0.f;
    return m;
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

  void Try(int x, int y, size_t i, float d, const float n[3]) {
    float photo;
    const float c = cost_model_.Cost(x, y, d, n, &photo, cost_[i]);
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

  PatchCost cost_model_;
  View rv_;
  float dmin_, dmax_;
  const PatchMatchOptions& o_;
  uint32_t seed_;
  int W_ = 0, H_ = 0;
  Eigen::Matrix3f Kinv_;
  bool geometric_ = false;
  std::vector<float> depth_, normal_, cost_, photo_;
};

}  // namespace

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
  for (int r = 0; r < n; ++r)
    if (pred.frames[r].registered) ConsistencyVote(maps, intr, opt, r, pred);
}

}  // namespace dage
