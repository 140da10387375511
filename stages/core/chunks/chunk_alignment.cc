#include "stages/core/chunks/chunk_alignment.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <unordered_map>

#include "scene/pose.h"

namespace dage {
namespace {

int FindFrame(const Prediction& p, const std::string& name) {
  for (size_t i = 0; i < p.frames.size(); ++i)
    if (p.frames[i].name == name) return int(i);
  return -1;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

struct Pairs {
  std::vector<Eigen::Vector3d> src, dst;  // b world, a world
  std::vector<double> weight, depth_a;
  std::vector<double> depth_b;            // tracks: the point's depth in the shared frame of chunk b
};

// Pixel-by-pixel pairs of the pointmaps of one frame in both chunks (maps of one size; a map of
// another size is sampled at the same relative position).
void PointmapPairs(const FramePrediction& fa, const FramePrediction& fb, int max_points, Pairs& out) {
  if (fa.points.empty() || fb.points.empty()) return;
  const int W = fa.points.cols, H = fa.points.rows;
  const int stride = std::max(1, int(std::ceil(std::sqrt(double(W) * H / std::max(1, max_points)))));
  for (int y = stride / 2; y < H; y += stride)
    for (int x = stride / 2; x < W; x += stride) {
      const int xb = std::min(fb.points.cols - 1, int((x + 0.5) * fb.points.cols / W)), yb = std::min(fb.points.rows - 1, int((y + 0.5) * fb.points.rows / H));
      const float ca = fa.confidence.at<float>(y, x), cb = fb.confidence.at<float>(yb, xb);
      if (!(ca > 0) || !(cb > 0)) continue;
      const cv::Vec3f pa = fa.points.at<cv::Vec3f>(y, x), pb = fb.points.at<cv::Vec3f>(yb, xb);
      if (!(std::isfinite(pa[2]) && std::isfinite(pb[2]) && pa[2] > 0 && pb[2] > 0)) continue;
      out.dst.push_back(fa.pose.CameraToWorld(Eigen::Vector3d(pa[0], pa[1], pa[2])));
      out.src.push_back(fb.pose.CameraToWorld(Eigen::Vector3d(pb[0], pb[1], pb[2])));
      out.weight.push_back(std::sqrt(double(ca) * double(cb)));
      out.depth_a.push_back(pa[2]);
    }
}

// The widest angle (rad) between the ray from frame `frame` to point k and the ray from another
// frame of its track: how well the point's depth along that ray is determined.
double WidestAngle(const Prediction& p, int k, int frame) {
  const SparsePoint& sp = p.sparse.points[k];
  const Eigen::Vector3d ray = (sp.xyz - p.frames[frame].pose.Centre()).normalized();
  double widest = 0;
  for (const auto& te : sp.track) {
    if (te.frame == frame || te.frame < 0 || te.frame >= int(p.frames.size())) continue;
    const Eigen::Vector3d other = (sp.xyz - p.frames[te.frame].pose.Centre()).normalized();
    widest = std::max(widest, std::acos(std::clamp(ray.dot(other), -1.0, 1.0)));
  }
  return widest;
}

// Points of the two sparse models observed at one keypoint of a shared frame (features of an
// image are the same in every chunk, so a keypoint index names the same image point). Weight:
// the square of the narrower of the two chunks' widest viewing angles, since a depth's error
// grows as one over the angle (a point that one chunk saw only from the frames near its edge
// says little about the scale).
void TrackPairs(const Prediction& a, int ia, const Prediction& b, int ib, Pairs& out) {
  auto point_of_keypoint = [](const Prediction& p, int frame) {
    std::unordered_map<int, int> m;
    for (int k = 0; k < int(p.sparse.points.size()); ++k)
      for (const auto& te : p.sparse.points[k].track)
        if (te.frame == frame) m[te.keypoint] = k;
    return m;
  };
  if (a.sparse.Empty() || b.sparse.Empty()) return;
  const auto ma = point_of_keypoint(a, ia), mb = point_of_keypoint(b, ib);
  for (const auto& [kp, pa] : ma) {
    const auto it = mb.find(kp);
    if (it == mb.end()) continue;
    const Eigen::Vector3d xa = a.sparse.points[pa].xyz, xb = b.sparse.points[it->second].xyz;
    const double za = a.frames[ia].pose.WorldToCamera(xa).z(), zb = b.frames[ib].pose.WorldToCamera(xb).z();
    if (!(za > 0) || !(zb > 0)) continue;
    const double angle = std::min(WidestAngle(a, pa, ia), WidestAngle(b, it->second, ib));
    out.dst.push_back(xa);
    out.src.push_back(xb);
    out.weight.push_back(angle * angle);
    out.depth_a.push_back(za);
    out.depth_b.push_back(zb);
  }
}

double WeightedMedian(std::vector<std::pair<double, double>> value_weight) {
  std::sort(value_weight.begin(), value_weight.end());
  double total = 0;
  for (const auto& [v, w] : value_weight) total += w;
  double run = 0;
  for (const auto& [v, w] : value_weight)
    if ((run += w) >= 0.5 * total) return v;
  return value_weight.empty() ? 0.0 : value_weight.back().first;
}

// Poses alone: the chordal mean of R_a R_b^T, the scale from the spread of the camera centres
// about their mean (or given_scale when not null), the translation from the means.
ChunkFit FitPoses(const std::vector<const FramePrediction*>& fa, const std::vector<const FramePrediction*>& fb, bool with_scale,
                  const double* given_scale = nullptr) {
  ChunkFit fit;
  fit.method = "poses";
  fit.frames = int(fa.size());
  if (fa.empty()) {
    fit.why = "no shared frame is registered in both chunks";
    return fit;
  }
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  Eigen::Vector3d ma = Eigen::Vector3d::Zero(), mb = Eigen::Vector3d::Zero();
  for (size_t k = 0; k < fa.size(); ++k) {
    M += fa[k]->pose.R * fb[k]->pose.R.transpose();
    ma += fa[k]->pose.t;
    mb += fb[k]->pose.t;
  }
  ma /= double(fa.size());
  mb /= double(fa.size());
  fit.b_to_a.R = NearestRotation(M);
  double sa = 0, sb = 0;
  for (size_t k = 0; k < fa.size(); ++k) {
    sa += (fa[k]->pose.t - ma).squaredNorm();
    sb += (fb[k]->pose.t - mb).squaredNorm();
  }
  if (with_scale && given_scale) {
    fit.b_to_a.s = *given_scale;
  } else if (with_scale) {
    if (!(sb > 0) || !(sa > 0)) {
      fit.why = "the shared frames' cameras do not move (no scale between the chunks)";
      return fit;
    }
    fit.b_to_a.s = std::sqrt(sa / sb);
  }
  fit.b_to_a.t = ma - fit.b_to_a.s * fit.b_to_a.R * mb;
  double e2 = 0;
  for (size_t k = 0; k < fa.size(); ++k) e2 += (fa[k]->pose.t - fit.b_to_a(fb[k]->pose.t)).squaredNorm();
  fit.rmse = fit.median_residual = std::sqrt(e2 / fa.size());
  fit.median_depth = std::sqrt(sa / fa.size());  // the centres' spread is the only length here
  fit.pairs = int(fa.size());
  fit.inlier_share = 1.0;
  fit.ok = true;
  return fit;
}

}  // namespace

ChunkFit AlignChunks(const Prediction& a, const Prediction& b, const std::vector<std::string>& shared, bool with_scale, const ChunkOptions& opt) {
  std::vector<const FramePrediction*> fa, fb;
  std::vector<std::pair<int, int>> idx;
  for (const auto& name : shared) {
    const int ia = FindFrame(a, name), ib = FindFrame(b, name);
    if (ia < 0 || ib < 0 || !a.frames[ia].registered || !b.frames[ib].registered) continue;
    fa.push_back(&a.frames[ia]);
    fb.push_back(&b.frames[ib]);
    idx.emplace_back(ia, ib);
  }
  // Shared tracks are exact correspondences (the same keypoint of the same image); dense maps
  // are the fallback for cores without tracks.
  Pairs pairs;
  std::string method = "tracks";
  for (const auto& [ia, ib] : idx) TrackPairs(a, ia, b, ib, pairs);
  if (pairs.src.size() < 100) {
    pairs = Pairs{};
    method = "pointmaps";
    for (size_t k = 0; k < fa.size(); ++k) PointmapPairs(*fa[k], *fb[k], opt.max_points_per_frame, pairs);
  }
  if (pairs.src.size() < 20) return FitPoses(fa, fb, with_scale);
  if (method == "tracks") {
    // Each chunk's poses of the shared frames are what its bundle adjustment fixed best; what
    // they leave open is the scale, and the ratio of one point's depths in the same frame of the
    // two chunks measures it without any rotation or translation entering. So: rotation and
    // translation from the shared poses, the scale as the weighted median depth ratio.
    std::vector<std::pair<double, double>> ratios;
    for (size_t k = 0; k < pairs.src.size(); ++k)
      if (pairs.weight[k] > 0) ratios.push_back({pairs.depth_a[k] / pairs.depth_b[k], pairs.weight[k]});
    if (!ratios.empty()) {
      const double scale = with_scale ? WeightedMedian(ratios) : 1.0;
      ChunkFit fit = FitPoses(fa, fb, with_scale, &scale);
      if (!fit.ok) return fit;
      fit.method = "tracks (poses, depth ratios)";
      fit.pairs = int(ratios.size());
      fit.median_depth = Median(pairs.depth_a);
      std::vector<double> res;
      double within = 0, total = 0;
      for (size_t k = 0; k < pairs.src.size(); ++k) {
        res.push_back((pairs.dst[k] - fit.b_to_a(pairs.src[k])).norm());
        if (!(pairs.weight[k] > 0)) continue;
        total += pairs.weight[k];
        if (std::abs(scale * pairs.depth_b[k] / pairs.depth_a[k] - 1.0) < opt.huber_delta) within += pairs.weight[k];
      }
      double e2 = 0;
      for (double r : res) e2 += r * r;
      fit.rmse = std::sqrt(e2 / double(res.size()));
      fit.median_residual = Median(res);
      fit.inlier_share = total > 0 ? within / total : 0.0;
      return fit;
    }
  }

  // The least confident pairs out (a quantile of the pair weights), then Huber IRLS with the
  // threshold relative to the scene depth, so the option means the same at any scale.
  if (opt.confidence_quantile > 0 && method == "pointmaps") {
    std::vector<double> w = pairs.weight;
    const size_t q = std::min(w.size() - 1, size_t(opt.confidence_quantile * w.size()));
    std::nth_element(w.begin(), w.begin() + q, w.end());
    const double floor = w[q];
    for (auto& x : pairs.weight)
      if (x < floor) x = 0;
  }
  ChunkFit fit;
  fit.method = method;
  fit.frames = int(fa.size());
  fit.median_depth = Median(pairs.depth_a);
  RobustSim3Options ro;
  ro.huber_delta = opt.huber_delta * fit.median_depth;
  ro.iterations = opt.irls_iterations;
  const RobustSim3Result r = RobustSim3(pairs.src, pairs.dst, pairs.weight, with_scale, ro);
  fit.b_to_a = r.transform;
  fit.pairs = r.pairs;
  fit.rmse = r.rmse;
  fit.median_residual = r.median_residual;
  fit.inlier_share = r.inlier_share;
  fit.ok = r.pairs >= 3;
  if (!fit.ok) fit.why = "too few point pairs on the shared frames";
  return fit;
}

}  // namespace dage
