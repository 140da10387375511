#include "stages/eval/scan_alignment.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>

#include "fusion/cloud_ops.h"
#include "stages/eval/scan_protocols.h"

namespace dage {

PointCloud Transformed(const PointCloud& c, const Sim3& T) {
  PointCloud o = c;
  for (auto& p : o.points) p = T(p.cast<double>()).cast<float>();
  for (auto& n : o.normals) n = (T.R * n.cast<double>()).cast<float>();
  return o;
}

Sim3 Compose(const Sim3& a, const Sim3& b) {
  Sim3 o;
  o.s = a.s * b.s;
  o.R = a.R * b.R;
  o.t = a.s * (a.R * b.t) + a.t;
  return o;
}

namespace {

// Every k-th point so that at most max_points remain (Open3D's uniform_down_sample).
PointCloud UniformThin(const PointCloud& c, size_t max_points) {
  if (c.size() <= max_points) return c;
  const size_t k = size_t(std::lround(double(c.size()) / max_points));
  PointCloud o;
  for (size_t i = 0; i < c.size(); i += std::max<size_t>(1, k)) o.points.push_back(c.points[i]);
  return o;
}

// ICP with scale on fixed clouds, stopping as Open3D does (the toolbox's ICPConvergenceCriteria
// 1e-6): when neither the inlier share nor the inlier RMSE changes by more than that, relatively.
Sim3 IcpWithScale(const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Vector3f>& dst, const NearestNeighbours& nn, double max_corr,
                  int iterations, bool with_scale) {
  Sim3 T;
  std::vector<int> corr(src.size());
  std::vector<float> dist(src.size());
  double prev_fitness = -1, prev_rmse = -1;
  for (int it = 0; it < iterations; ++it) {
#pragma omp parallel for schedule(static)
    for (long i = 0; i < long(src.size()); ++i) {
      const int j = nn.Nearest(T(src[i].cast<double>()).cast<float>(), &dist[i]);
      corr[i] = j >= 0 && dist[i] <= max_corr ? j : -1;
    }
    std::vector<Eigen::Vector3d> a, b;
    double sq = 0;
    for (size_t i = 0; i < src.size(); ++i)
      if (corr[i] >= 0) {
        a.push_back(src[i].cast<double>());
        b.push_back(dst[corr[i]].cast<double>());
        sq += double(dist[i]) * dist[i];
      }
    if (a.size() < 3) break;
    const double fitness = double(a.size()) / src.size(), rmse = std::sqrt(sq / a.size());
    if (prev_fitness >= 0 && std::abs(fitness - prev_fitness) <= 1e-6 * prev_fitness && std::abs(rmse - prev_rmse) <= 1e-6 * std::max(prev_rmse, 1e-30))
      break;
    prev_fitness = fitness;
    prev_rmse = rmse;
    T = Umeyama(a, b, with_scale);
  }
  return T;
}

}  // namespace

Sim3 RefineAlignmentToScan(const PointCloud& recon, const PointCloud& scan, const Sim3& init, const CropVolume* crop,
                           const ScanAlignmentOptions& opt, std::vector<IcpStageReport>* stages, ScanAlignmentOutcome* outcome) {
  // F-score at 2 tau between the (cropped, thinned) clouds under a transform: both directions,
  // so that shrinking the reconstruction onto part of the scan does not count as better.
  PointCloud scan_thin = crop ? Crop(scan, *crop) : scan;
  scan_thin = UniformThin(scan_thin, opt.max_points);
  const NearestNeighbours scan_thin_nn(scan_thin.points);
  auto fscore_at_2tau = [&](const Sim3& X) {
    PointCloud s = Transformed(recon, X);
    if (crop) s = Crop(s, *crop);
    s = UniformThin(s, opt.max_points);
    if (s.size() == 0 || scan_thin.size() == 0) return 0.0;
    auto share = [&](const std::vector<float>& d) {
      size_t n = 0;
      for (float x : d) n += x <= 2 * opt.tau;
      return double(n) / d.size();
    };
    const double p = share(NearestDistances(s.points, scan_thin_nn)), r = share(NearestDistances(scan_thin.points, s.points));
    return p + r > 0 ? 2 * p * r / (p + r) : 0.0;
  };
  const double initial_fscore = fscore_at_2tau(init);
  Sim3 T = init;
  struct Level { double voxel, corr; };
  const Level levels[] = {{opt.tau, 80 * opt.tau}, {opt.tau / 2, 20 * opt.tau}, {0, 2 * opt.tau}};
  for (const Level& L : levels) {
    PointCloud s = Transformed(recon, T), t = scan;
    if (crop) { s = Crop(s, *crop); t = Crop(t, *crop); }
    if (L.voxel > 0) { s = VoxelDownsample(s, L.voxel); t = VoxelDownsample(t, L.voxel); }
    else { s = UniformThin(s, opt.max_points); t = UniformThin(t, opt.max_points); }
    IcpStageReport rep;
    rep.voxel = L.voxel;
    rep.max_correspondence = L.corr;
    rep.recon_points = s.size();
    rep.scan_points = t.size();
    if (s.size() >= 3 && t.size() >= 3) {
      const NearestNeighbours t_nn(t.points);
      const Sim3 step = IcpWithScale(s.points, t.points, t_nn, L.corr, opt.iterations, opt.with_scale);
      T = Compose(step, T);
      const std::vector<float> d = NearestDistances(Transformed(s, step).points, t_nn);
      size_t n = 0;
      double sq = 0;
      for (float x : d)
        if (x <= L.corr) { ++n; sq += double(x) * x; }
      rep.inlier_share = d.empty() ? 0 : double(n) / d.size();
      rep.inlier_rmse = n ? std::sqrt(sq / n) : 0;
    }
    spdlog::debug("scan alignment: voxel {:.4g}, correspondences to {:.4g}: {} / {} points, inliers {:.3f}, RMSE {:.4g}", L.voxel, L.corr, rep.recon_points,
                  rep.scan_points, rep.inlier_share, rep.inlier_rmse);
    if (stages) stages->push_back(rep);
  }
  const double refined_fscore = fscore_at_2tau(T);
  const bool keep = refined_fscore >= initial_fscore;
  spdlog::debug("scan alignment: F-score at 2 tau {:.4f} initially, {:.4f} refined: {}", initial_fscore, refined_fscore, keep ? "refinement kept" : "initial kept");
  if (outcome) *outcome = {keep, initial_fscore, refined_fscore};
  return keep ? T : init;
}

}  // namespace dage
