#include "stages/core/classical/patch_match.h"

#include <omp.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <opencv2/imgproc.hpp>

#include "base/error.h"
#include "base/progress.h"
#include "stages/core/classical/patch_match_cost.h"
#include "stages/core/classical/patch_match_internal.h"
#include "stages/core/classical/patch_match_units.h"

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

  // Photometric pass. Starts from init's planes when given (the coarser level's result,
  // upsampled to this resolution), else from random planes plus the sparse points the frame sees;
  // refinement ranges start at step first_step (they continue across levels).
  DepthNormalMap Run(const std::vector<SparseSeed>& seeds, const DepthNormalMap* init, int iterations, int first_step) {
    geometric_ = false;
    cost_model_.SetGeometric(false);
    const size_t N = size_t(W_) * H_;
    Allocate(N);
#pragma omp parallel for schedule(dynamic, 8)
    for (int y = 0; y < H_; ++y)
      for (int x = 0; x < W_; ++x) {
        const size_t i = size_t(y) * W_ + x;
        float n[3];
        if (init && init->depth[i] > 0) {
          depth_[i] = init->depth[i];
          std::copy(&init->normal[3 * i], &init->normal[3 * i] + 3, n);
        } else {
          RandomHypothesis(x, y, 0, depth_[i], n);
        }
        std::copy(n, n + 3, &normal_[3 * i]);
        cost_[i] = cost_model_.Cost(x, y, depth_[i], n, &photo_[i], 2.f);
      }
    // Sparse points: a fronto-parallel plane at the point's depth, kept where it scores better
    // than the start; propagation spreads it to its neighbours.
    for (const auto& sd : seeds) {
      if (sd.x < 0 || sd.y < 0 || sd.x >= W_ || sd.y >= H_ || !(sd.depth > 0)) continue;
      const size_t i = size_t(sd.y) * W_ + sd.x;
      float n[3] = {0.f, 0.f, -1.f};
      FaceCamera(sd.x, sd.y, n);
      Try(sd.x, sd.y, i, sd.depth, n);
    }
    explore_ = init == nullptr;
    for (int it = 0; it < iterations; ++it) Iterate(it, first_step + it);
    return Result(false);
  }

  // Geometric pass from the reference frame's photometric map; the sources must carry theirs.
  DepthNormalMap RunGeometric(const DepthNormalMap& init, int first_step) {
    geometric_ = true;
    explore_ = false;
    cost_model_.SetGeometric(true);
    const size_t N = size_t(W_) * H_;
    Allocate(N);
#pragma omp parallel for schedule(dynamic, 8)
    for (int y = 0; y < H_; ++y)
      for (int x = 0; x < W_; ++x) {
        const size_t i = size_t(y) * W_ + x;
        float n[3];
        if (init.depth[i] != 0) {
          depth_[i] = std::abs(init.depth[i]);
          std::copy(&init.normal[3 * i], &init.normal[3 * i] + 3, n);
        } else {
          RandomHypothesis(x, y, 0, depth_[i], n);
        }
        std::copy(n, n + 3, &normal_[3 * i]);
        cost_[i] = cost_model_.Cost(x, y, depth_[i], n, &photo_[i], 1e9f);
      }
    for (int it = 0; it < o_.geom_iterations; ++it) Iterate(it, first_step + it);
    return Result(true);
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

  // The maps; with filter, pixels whose photometric cost is above the threshold or whose window
  // is textureless get depth 0 (what the geometric pass and the vote read). Unfiltered maps
  // initialise the next finer level.
  DepthNormalMap Result(bool filter) const {
    DepthNormalMap m;
    m.width = W_;
    m.height = H_;
    m.depth = depth_;
    m.normal = normal_;
    m.cost = photo_;  // the photometric part: what the cost threshold and confidence use
    if (filter) FilterByCost(m);
    return m;
  }

 public:
  // Propagation candidates (1-8): the 4 nearest pixels, then 4 at distance 5.
  void SetNeighbours(int n) { num_neighbours_ = std::clamp(n, 1, 8); }

  // keep_rejected: a rejected pixel's depth is negated instead of zeroed. Readers of source
  // maps take only positive depths; the geometric pass of the same frame restarts from it (the
  // geometric cost may confirm what the photometric one alone could not).
  void FilterByCost(DepthNormalMap& m, bool keep_rejected = false) const {
    for (size_t i = 0; i < m.depth.size(); ++i)
      if (m.cost[i] > o_.ncc_cost_max || cost_model_.Textureless(i)) m.depth[i] = keep_rejected ? -std::abs(m.depth[i]) : 0.f;
  }

 private:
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
    // A textureless window's NCC says nothing: its depth is dropped at the end whatever it holds,
    // so it is not optimised (its neighbours do not read planes from it either, see below).
    if (cost_model_.Textureless(i)) return;
    static const int nb[8][2] = {{-1, 0}, {1, 0}, {0, -1}, {0, 1}, {-5, 0}, {5, 0}, {0, -5}, {0, 5}};
    // Planes already scored at this pixel in this update (its own first): neighbours often
    // offer the same plane (a region that has converged), and scoring it again changes nothing.
    float tried[9][4];
    int num_tried = 0;
    auto seen = [&](float d, const float n[3]) {
      for (int t = 0; t < num_tried; ++t)
        if (n[0] == tried[t][0] && n[1] == tried[t][1] && n[2] == tried[t][2] && std::abs(d - tried[t][3]) <= 1e-5f * tried[t][3]) return true;
      return false;
    };
    auto remember = [&](float d, const float n[3]) {
      tried[num_tried][0] = n[0]; tried[num_tried][1] = n[1]; tried[num_tried][2] = n[2]; tried[num_tried][3] = d;
      ++num_tried;
    };
    remember(depth_[i], &normal_[3 * i]);
    for (int c = 0; c < num_neighbours_; ++c) {
      const auto& o = nb[c];
      const int xj = x + o[0], yj = y + o[1];
      if (xj < 0 || yj < 0 || xj >= W_ || yj >= H_) continue;
      const size_t j = size_t(yj) * W_ + xj;
      if (!(depth_[j] > 0) || cost_model_.Textureless(j)) continue;
      const float d = PlaneDepthAt(x, y, j, xj, yj);
      if (d < dmin_ * 0.5f || d > dmax_ * 2.f) continue;
      float n[3] = {normal_[3 * j], normal_[3 * j + 1], normal_[3 * j + 2]};
      if (seen(d, n)) continue;
      remember(d, n);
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
    if (it == 0 && explore_) {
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
  bool explore_ = true;  // a fresh random plane per pixel in the first iteration
  int num_neighbours_ = 8;
  std::vector<float> depth_, normal_, cost_, photo_;
};

// A coarser level's planes at this level's pixels: each pixel takes the plane of the coarse pixel
// it lies in, with its depth re-intersected along its own ray (planes are resolution-free in
// camera space).
DepthNormalMap UpsamplePlanes(const DepthNormalMap& coarse, const Intrinsics& kc, const Intrinsics& kf) {
  DepthNormalMap fine;
  fine.width = kf.width;
  fine.height = kf.height;
  fine.depth.assign(size_t(kf.width) * kf.height, 0.f);
  fine.normal.assign(3 * fine.depth.size(), 0.f);
  const double sx = double(coarse.width) / kf.width, sy = double(coarse.height) / kf.height;
  for (int y = 0; y < kf.height; ++y)
    for (int x = 0; x < kf.width; ++x) {
      const int xc = std::min(coarse.width - 1, int((x + 0.5) * sx)), yc = std::min(coarse.height - 1, int((y + 0.5) * sy));
      const size_t j = size_t(yc) * coarse.width + xc, i = size_t(y) * kf.width + x;
      const float dc = coarse.depth[j];
      if (!(dc > 0)) continue;
      const float* n = &coarse.normal[3 * j];
      const float q = dc * float(n[0] * (xc - kc.cx) / kc.fx + n[1] * (yc - kc.cy) / kc.fy + n[2]);
      const float den = float(n[0] * (x - kf.cx) / kf.fx + n[1] * (y - kf.cy) / kf.fy + n[2]);
      const float d = std::abs(den) > 1e-6f ? q / den : dc;
      fine.depth[i] = d > 0.5f * dc && d < 2.f * dc ? d : dc;
      std::copy(n, n + 3, &fine.normal[3 * i]);
    }
  return fine;
}

}  // namespace

std::vector<char> PatchMatchFramesNeeded(const Prediction& pred, const PatchMatchOptions& opt, const PatchMatchUnit* only, bool with_priors) {
  const int n = int(pred.frames.size());
  std::vector<char> needed(n, 0);
  if (!only || with_priors) {
    for (int i = 0; i < n; ++i) needed[i] = pred.frames[i].registered;
    return needed;
  }
  if (only->frame < 0 || only->frame >= n || !pred.frames[only->frame].registered) return needed;
  auto add_with_sources = [&](int r) {
    needed[r] = 1;
    std::vector<int> srcs = SelectSourceFrames(pred, r, opt.num_sources, opt.min_tri_angle_deg);
    for (int s : srcs) needed[s] = 1;
    return srcs;
  };
  const std::vector<int> srcs = add_with_sources(only->frame);
  if (only->geometric)
    for (int s : srcs) add_with_sources(s);
  return needed;
}

int RunPatchMatch(const std::vector<Frame>& frames, const PatchMatchOptions& opt, Prediction& pred, const std::vector<cv::Mat>& depth_priors,
                  const std::string& unit_dir, const PatchMatchUnit* only) {
  const int n = int(frames.size());
  if (only && (only->frame < 0 || only->frame >= n)) Fail(unit_dir, "PatchMatch unit for frame " + std::to_string(only->frame) + " of " + std::to_string(n), "name a frame of this workspace");
  if (only && unit_dir.empty()) Fail("PatchMatch", "a single unit needs a unit folder to write its map to", "pass the stage's work folder");
  // A unit touches only its frame's neighbourhood: the other frames' images are neither needed
  // nor, in a worker process, loaded.
  const std::vector<char> needed = PatchMatchFramesNeeded(pred, opt, only, !depth_priors.empty());
  // Level 0 is the working resolution (scale, max_side); level l halves level l-1. The coarsest
  // level is solved from random planes, every finer one starts from the level below.
  // Coarse levels stop before the long side falls below min_coarse_side_px: below that the NCC
  // window covers too much of the image for the planes to mean anything.
  int levels = 1;
  {
    int side = 0;
    for (int i = 0; i < n; ++i)
      if (pred.frames[i].registered) {
        const Intrinsics& full = pred.frames[i].intrinsics;
        const int s0 = std::max(full.width, full.height);
        side = std::max(side, int(std::min<double>(s0 * opt.scale, opt.max_side)));
      }
    while (levels <= opt.coarse_levels && (side >> levels) >= opt.min_coarse_side_px) ++levels;
  }
  std::vector<std::vector<GrayImage>> gray(levels, std::vector<GrayImage>(n));
  std::vector<std::vector<Intrinsics>> intr(levels, std::vector<Intrinsics>(n));
  for (int i = 0; i < n; ++i) {
    if (!pred.frames[i].registered) continue;
    const Intrinsics& full = pred.frames[i].intrinsics;
    double s = opt.scale;
    const int side = std::max(full.width, full.height);
    if (side * s > opt.max_side) s = double(opt.max_side) / side;
    int w = std::max(8, int(std::lround(full.width * s))), h = std::max(8, int(std::lround(full.height * s)));
    cv::Mat g, gf;
    if (needed[i]) {
      if (frames[i].image.empty()) Fail(frames[i].name, "has no image loaded for the dense pass", "report this as a bug");
      cv::cvtColor(frames[i].image, g, cv::COLOR_RGB2GRAY);
      g.convertTo(gf, CV_32F, 1.0 / 255.0);
    }
    for (int l = 0; l < levels; ++l) {
      if (l > 0) {
        w = std::max(8, (w + 1) / 2);
        h = std::max(8, (h + 1) / 2);
      }
      intr[l][i] = full.Rescaled(w, h);
      if (!needed[i]) continue;
      if (gf.cols != w || gf.rows != h) cv::resize(gf, gf, cv::Size(w, h), 0, 0, cv::INTER_AREA);
      gray[l][i] = GrayImage::FromMat(gf.ptr<float>(), w, h);
    }
  }
  // Per reference frame: sources, depth range (from the sparse points it sees; fallback: source
  // baselines) and the sparse points as seeds (pixel coordinates at level 0).
  struct RefSetup {
    std::vector<int> srcs;
    float dmin = 0, dmax = 0;
    std::vector<SparseSeed> seeds;
  };
  std::vector<RefSetup> setup(n);
  for (int r = 0; r < n; ++r) {
    if (!needed[r]) continue;
    RefSetup& su = setup[r];
    su.srcs = SelectSourceFrames(pred, r, opt.num_sources, opt.min_tri_angle_deg);
    if (su.srcs.empty()) {
      spdlog::warn("mvs: frame '{}' has no source frames; no depth", pred.frames[r].name);
      continue;
    }
    const View rv = MakeView(pred.frames[r], intr[0][r]);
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
  // Depth priors: resampled to level 0, scaled to the sparse points (per frame when it sees
  // enough of them, else one scale for all), and the depth range narrowed around them.
  std::vector<cv::Mat> prior(n);
  if (!depth_priors.empty()) {
    std::vector<std::vector<double>> ratios(n);
    std::vector<double> all;
    for (int r = 0; r < n; ++r) {
      if (!pred.frames[r].registered || size_t(r) >= depth_priors.size() || depth_priors[r].empty() || setup[r].srcs.empty()) continue;
      cv::resize(depth_priors[r], prior[r], cv::Size(intr[0][r].width, intr[0][r].height), 0, 0, cv::INTER_NEAREST);
      for (const auto& sd : setup[r].seeds) {
        if (sd.x < 0 || sd.y < 0 || sd.x >= prior[r].cols || sd.y >= prior[r].rows) continue;
        const float d = prior[r].at<float>(sd.y, sd.x);
        if (d > 0) ratios[r].push_back(sd.depth / d);
      }
      all.insert(all.end(), ratios[r].begin(), ratios[r].end());
    }
    auto median = [](std::vector<double> v) {
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      return v[v.size() / 2];
    };
    if (all.empty())
      Fail(opt.depth_prior, "no sparse point falls on a known depth of the priors, so their scale cannot be aligned",
           "check that the prior files belong to these frames");
    const double global = median(all);
    for (int r = 0; r < n; ++r) {
      if (prior[r].empty()) continue;
      prior[r] *= ratios[r].size() >= 20 ? median(ratios[r]) : global;
      std::vector<float> z;
      for (int y = 0; y < prior[r].rows; ++y)
        for (int x = 0; x < prior[r].cols; ++x)
          if (prior[r].at<float>(y, x) > 0) z.push_back(prior[r].at<float>(y, x));
      if (z.size() < 100) continue;
      std::sort(z.begin(), z.end());
      setup[r].dmin = std::max(1e-6f, float(z[z.size() / 100] / opt.prior_range_factor));
      setup[r].dmax = float(z[z.size() - 1 - z.size() / 100] * opt.prior_range_factor);
    }
  }
  // A prior as the coarsest level's start. Its per-pixel noise is cut first (a 5x5 median, then
  // averaging down to the level over known pixels only); planes follow its local slope where it
  // is smooth and face the camera across depth jumps.
  auto prior_planes = [&](int l, int r) {
    DepthNormalMap m;
    if (prior[r].empty()) return m;
    const Intrinsics& k = intr[l][r];
    cv::Mat med, known, d, weight;
    cv::medianBlur(prior[r], med, 5);
    known = cv::Mat(med > 0);
    known.convertTo(known, CV_32F, 1.0 / 255.0);
    cv::resize(med, d, cv::Size(k.width, k.height), 0, 0, cv::INTER_AREA);
    cv::resize(known, weight, cv::Size(k.width, k.height), 0, 0, cv::INTER_AREA);
    m.width = k.width;
    m.height = k.height;
    m.depth.assign(size_t(k.width) * k.height, 0.f);
    m.normal.assign(3 * m.depth.size(), 0.f);
    for (int y = 0; y < k.height; ++y)
      for (int x = 0; x < k.width; ++x)
        if (weight.at<float>(y, x) > 0.5f) m.depth[size_t(y) * k.width + x] = d.at<float>(y, x) / weight.at<float>(y, x);
    auto point = [&](int x, int y) {
      const float z = m.depth[size_t(y) * k.width + x];
      return Eigen::Vector3f(float((x - k.cx) / k.fx) * z, float((y - k.cy) / k.fy) * z, z);
    };
    for (int y = 0; y < k.height; ++y)
      for (int x = 0; x < k.width; ++x) {
        const size_t i = size_t(y) * k.width + x;
        const Eigen::Vector3f ray = Eigen::Vector3f(float((x - k.cx) / k.fx), float((y - k.cy) / k.fy), 1.f).normalized();
        Eigen::Vector3f n = -ray;
        const bool inside = x > 0 && y > 0 && x + 1 < k.width && y + 1 < k.height;
        if (inside && m.depth[i] > 0) {
          const float z = m.depth[i];
          const float zs[4] = {m.depth[i - 1], m.depth[i + 1], m.depth[i - k.width], m.depth[i + k.width]};
          bool smooth = true;
          for (float v : zs) smooth &= v > 0 && std::abs(v - z) < 0.05f * z;
          if (smooth) {
            const Eigen::Vector3f g = (point(x + 1, y) - point(x - 1, y)).cross(point(x, y + 1) - point(x, y - 1));
            if (g.norm() > 0) n = g.normalized();
            if (n.dot(ray) > 0) n = -n;
          }
        }
        std::copy(n.data(), n.data() + 3, &m.normal[3 * i]);
      }
    return m;
  };
  auto make_matcher = [&](int l, int r, const std::vector<DepthNormalMap>* source_maps) {
    const View rv = MakeView(pred.frames[r], intr[l][r]);
    std::vector<SourceGeom> sg;
    for (int s : setup[r].srcs) {
      const View sv = MakeView(pred.frames[s], intr[l][s]);
      SourceGeom g;
      const Eigen::Matrix3d Rrel = sv.R * rv.R.transpose();
      const Eigen::Vector3d trel = sv.t - Rrel * rv.t;
      g.R = Rrel.cast<float>();
      g.t = trel.cast<float>();
      g.Ks = sv.K.cast<float>();
      g.Ks_inv = sv.Kinv.cast<float>();
      g.img = &gray[l][s];
      if (source_maps) g.map = &(*source_maps)[s];
      sg.push_back(g);
    }
    return PatchMatcher(gray[l][r], rv, sg, setup[r].dmin, setup[r].dmax, opt, opt.seed * 7919u + uint32_t(r) + 104729u * uint32_t(l));
  };
  auto seeds_at = [&](int l, int r) {
    std::vector<SparseSeed> out = setup[r].seeds;
    const double sx = double(intr[l][r].width) / intr[0][r].width, sy = double(intr[l][r].height) / intr[0][r].height;
    for (auto& sd : out) {
      sd.x = int(std::lround((sd.x + 0.5) * sx - 0.5));
      sd.y = int(std::lround((sd.y + 0.5) * sy - 0.5));
    }
    return out;
  };

  const bool geometric = opt.geom_iterations > 0;
  std::vector<DepthNormalMap> photo(n), maps(n);
  // Refinement step at the start of each level: the perturbation range halves with every
  // iteration, across levels.
  std::vector<int> level_iterations(levels), level_step(levels);
  {
    int step = 0;
    for (int l = levels - 1; l >= 0; --l) {
      level_iterations[l] = l == levels - 1 ? opt.iterations : l == 0 ? opt.finest_iterations : opt.fine_iterations;
      level_step[l] = step;
      step += level_iterations[l];
    }
  }
  const int final_step = level_step[0] + level_iterations[0];
  // What a frame's photometric map is computed from: its image and its sources' at the working
  // resolution, their cameras, its depth range, seeds and prior, the levels and the options
  // (which the stage key, and so unit_dir, already names).
  PatchMatchUnitStore store(unit_dir);
  // Each view (image, camera, pose) digested once; a frame's fingerprint names its own view's
  // digest and its sources'.
  std::vector<std::string> view_fp(n);
  for (int i = 0; i < n; ++i) {
    if (!needed[i]) continue;
    UnitFingerprint fp;
    fp.Add(pred.frames[i].name);
    const Intrinsics& k = intr[0][i];
    for (double v : {k.fx, k.fy, k.cx, k.cy}) fp.Add(v);
    fp.Add(k.width), fp.Add(k.height);
    fp.Add(pred.frames[i].pose.R.data(), 9 * sizeof(double));
    fp.Add(pred.frames[i].pose.t.data(), 3 * sizeof(double));
    fp.AddVector(gray[0][i].px);
    view_fp[i] = fp.Digest();
  }
  std::vector<std::string> photo_fp(n);
  for (int r = 0; r < n; ++r) {
    if (!needed[r] || setup[r].srcs.empty()) continue;
    // (A unit's outermost frames, sources of its sources, lack their own sources' views.)
    if (std::any_of(setup[r].srcs.begin(), setup[r].srcs.end(), [&](int q) { return view_fp[q].empty(); })) continue;
    UnitFingerprint fp;
    fp.Add(levels), fp.Add(setup[r].dmin), fp.Add(setup[r].dmax), fp.Add(opt.seed);
    fp.Add(view_fp[r]);
    for (int s : setup[r].srcs) fp.Add(view_fp[s]);
    for (const auto& sd : setup[r].seeds) fp.Add(sd.x), fp.Add(sd.y), fp.Add(sd.depth);
    fp.Add(int(prior[r].empty()));
    if (!prior[r].empty()) fp.Add(prior[r].data, prior[r].total() * prior[r].elemSize());
    photo_fp[r] = fp.Digest();
  }
  // Frame by frame, coarse to fine: a level of one frame needs only that frame's coarser level,
  // so each frame's photometric map is one unit.
  // A single geometric unit reads the photometric maps of its frame and its sources; a single
  // photometric unit computes only its own.
  std::vector<char> photo_wanted(n, only == nullptr), photo_read_only(n, 0);
  if (only) {
    if (!only->geometric) {
      photo_wanted[only->frame] = 1;
    } else {
      photo_read_only[only->frame] = 1;
      for (int s : setup[only->frame].srcs) photo_read_only[s] = 1;
    }
  }
  Progress prog("mvs", only ? 1 : pred.NumRegistered() * (1 + (geometric ? 1 : 0)));
  const auto t0 = std::chrono::steady_clock::now();
  for (int r = 0; r < n; ++r) {
    if (!pred.frames[r].registered || !(photo_wanted[r] || photo_read_only[r])) continue;
    Progress::ThrowIfInterrupted("PatchMatch stereo (frame " + pred.frames[r].name + ")");
    if (!setup[r].srcs.empty() && !store.Load("photometric", r, photo_fp[r], &photo[r])) {
      if (photo_read_only[r])
        Fail(unit_dir, "has no photometric map of frame " + std::to_string(r) + " (" + pred.frames[r].name + ") for the geometric unit of frame " +
                           std::to_string(only->frame),
             "run unit photometric:" + std::to_string(r) + " first");
      for (int l = levels - 1; l >= 0; --l) {
        const DepthNormalMap init = l == levels - 1 ? prior_planes(l, r) : UpsamplePlanes(photo[r], intr[l + 1][r], intr[l][r]);
        PatchMatcher m = make_matcher(l, r, nullptr);
        if (l != levels - 1) m.SetNeighbours(opt.fine_neighbours);
        photo[r] = m.Run(seeds_at(l, r), init.depth.empty() ? nullptr : &init, level_iterations[l], level_step[l]);
        if (l == 0) m.FilterByCost(photo[r], /*keep_rejected=*/geometric);
      }
      photo[r].sources = setup[r].srcs;
      store.Save("photometric", r, photo_fp[r], photo[r]);
    }
    if (photo_wanted[r]) prog.Tick();
  }
  if (only && !only->geometric) return store.Reused();
  spdlog::debug("mvs: photometric pass, {} levels: {:.1f} s", levels, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  if (geometric) {
    const auto t1 = std::chrono::steady_clock::now();
    for (int r = 0; r < n; ++r) {
      if (!pred.frames[r].registered || (only && r != only->frame)) continue;
      Progress::ThrowIfInterrupted("PatchMatch stereo, geometric pass (frame " + pred.frames[r].name + ")");
      if (!photo[r].depth.empty()) {
        // The geometric map reads the photometric maps of the frame and its sources.
        UnitFingerprint fp;
        fp.Add(photo_fp[r]);
        for (int s : setup[r].srcs) fp.Add(photo_fp[s]);
        const std::string digest = fp.Digest();
        if (!store.Load("geometric", r, digest, &maps[r])) {
          PatchMatcher gm = make_matcher(0, r, &photo);
          if (levels > 1) gm.SetNeighbours(opt.fine_neighbours);
          maps[r] = gm.RunGeometric(photo[r], final_step);
          maps[r].sources = setup[r].srcs;
          store.Save("geometric", r, digest, maps[r]);
        }
      }
      prog.Tick();
    }
    photo.clear();
    spdlog::debug("mvs: geometric pass, {} iterations: {:.1f} s", opt.geom_iterations,
                  std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count());
  } else {
    maps = std::move(photo);
  }
  prog.Done();
  if (only) return store.Reused();

  // Geometric consistency: a pixel stays when enough other frames' depths, projected back,
  // land within a pixel-and-depth tolerance of it.
  for (int r = 0; r < n; ++r)
    if (pred.frames[r].registered) ConsistencyVote(maps, intr[0], opt, r, pred);
  return store.Reused();
}

}  // namespace dage
