#include "stages/eval/scan_protocols.h"

#include <algorithm>

#include "fusion/cloud_ops.h"

namespace dage {
namespace {

double ShareBelow(const std::vector<float>& d, double t) {
  if (d.empty()) return 0;
  size_t n = 0;
  for (float x : d) n += x < t;
  return double(n) / d.size();
}

double Harmonic(double a, double b) { return a + b > 0 ? 2 * a * b / (a + b) : 0; }

}  // namespace

std::vector<float> NearestDistances(const std::vector<Eigen::Vector3f>& from, const NearestNeighbours& to) {
  std::vector<float> d(from.size(), std::numeric_limits<float>::infinity());
#pragma omp parallel for schedule(static)
  for (long i = 0; i < long(from.size()); ++i) to.Nearest(from[i], &d[i]);  // an empty index leaves d at infinity
  return d;
}

std::vector<float> NearestDistances(const std::vector<Eigen::Vector3f>& from, const std::vector<Eigen::Vector3f>& to) {
  return NearestDistances(from, NearestNeighbours(to));
}

TanksAndTemplesScore ScoreTanksAndTemples(const PointCloud& recon, const PointCloud& scan, const CropVolume* crop, double tau,
                                          double plot_stretch, int curve_samples) {
  TanksAndTemplesScore s;
  s.tau = tau;
  s.voxel = tau / 2;
  s.recon = VoxelDownsample(crop ? Crop(recon, *crop) : recon, s.voxel);
  s.scan = VoxelDownsample(crop ? Crop(scan, *crop) : scan, s.voxel);
  s.recon_distance = NearestDistances(s.recon.points, s.scan.points);
  s.scan_distance = NearestDistances(s.scan.points, s.recon.points);
  s.precision = ShareBelow(s.recon_distance, tau);
  s.recall = ShareBelow(s.scan_distance, tau);
  s.fscore = Harmonic(s.precision, s.recall);
  for (int k = 1; k <= curve_samples; ++k) {
    const double d = plot_stretch * tau * k / curve_samples;
    s.curve_distance.push_back(d);
    s.curve_precision.push_back(ShareBelow(s.recon_distance, d));
    s.curve_recall.push_back(ShareBelow(s.scan_distance, d));
  }
  return s;
}

std::vector<Eigen::Vector3f> ThinToSpacing(const std::vector<Eigen::Vector3f>& pts, double spacing) {
  if (spacing <= 0) return pts;
  const NearestNeighbours nn(pts);
  std::vector<char> removed(pts.size(), 0);
  std::vector<Eigen::Vector3f> kept;
  for (size_t i = 0; i < pts.size(); ++i) {
    if (removed[i]) continue;
    kept.push_back(pts[i]);
    for (int j : nn.Within(pts[i], float(spacing))) removed[j] = 1;
  }
  return kept;
}

DtuScore ScoreDtu(const PointCloud& recon, const PointCloud& scan, const DtuObservationMask* mask, const Eigen::Vector4d* plane,
                  double spacing, double max_distance) {
  DtuScore s;
  s.spacing = spacing;
  s.max_distance = max_distance;
  const std::vector<Eigen::Vector3f> r = ThinToSpacing(recon.points, spacing), g = ThinToSpacing(scan.points, spacing);
  s.recon_points = r.size();
  s.scan_points = g.size();
  std::vector<Eigen::Vector3f> r_in_mask, g_above;
  for (const auto& p : r)
    if (!mask || mask->Observed(p)) r_in_mask.push_back(p);
  for (const auto& p : g)
    if (!plane || plane->head<3>().dot(p.cast<double>()) + (*plane)(3) > 0) g_above.push_back(p);
  auto mean_below = [max_distance](const std::vector<float>& d, size_t* used) {
    double sum = 0;
    *used = 0;
    for (float x : d)
      if (x < max_distance) { sum += x; ++*used; }
    return *used ? sum / *used : 0.0;
  };
  s.accuracy = mean_below(NearestDistances(r_in_mask, g), &s.recon_points_scored);
  s.completeness = mean_below(NearestDistances(g_above, r), &s.scan_points_scored);
  s.overall = 0.5 * (s.accuracy + s.completeness);
  return s;
}

std::vector<Eth3dScore> ScoreEth3d(const std::vector<float>& recon_distance, const std::vector<float>& scan_distance,
                                   const std::vector<double>& tolerances) {
  std::vector<Eth3dScore> out;
  for (double t : tolerances) {
    Eth3dScore e;
    e.tolerance = t;
    e.accuracy = ShareBelow(recon_distance, t);
    e.completeness = ShareBelow(scan_distance, t);
    e.f1 = Harmonic(e.accuracy, e.completeness);
    out.push_back(e);
  }
  return out;
}

}  // namespace dage
