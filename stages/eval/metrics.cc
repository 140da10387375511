#include "stages/eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "fusion/cloud_ops.h"

namespace dage {
namespace {
double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}
double Rmse(const std::vector<double>& v) {
  if (v.empty()) return 0;
  double s = 0;
  for (double x : v) s += x * x;
  return std::sqrt(s / v.size());
}
}  // namespace

TrajectoryMetrics EvaluateTrajectory(const std::vector<Pose>& est, const std::vector<Pose>& gt, bool with_scale) {
  TrajectoryMetrics m;
  const size_t n = std::min(est.size(), gt.size());
  std::vector<Eigen::Vector3d> a, b;
  for (size_t i = 0; i < n; ++i) { a.push_back(est[i].t); b.push_back(gt[i].t); }
  m.alignment = Umeyama(a, b, with_scale);
  // Rotation errors use the rotation that best aligns the orientations themselves (chordal
  // mean of R_gt R_est^T): centres alone leave the roll about a straight path undetermined.
  Eigen::Matrix3d acc = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < n; ++i) acc += gt[i].R * est[i].R.transpose();
  const Eigen::Matrix3d R_orient = n ? NearestRotation(acc) : Eigen::Matrix3d::Identity();
  std::vector<Pose> al(n);
  double sum = 0;
  for (size_t i = 0; i < n; ++i) {
    al[i] = MovePose(m.alignment, est[i]);
    const double e = (al[i].t - gt[i].t).norm();
    m.position_errors.push_back(e);
    sum += e;
    m.rotation_errors_deg.push_back(RotationAngleDeg(R_orient * est[i].R, gt[i].R));
  }
  if (n == 0) return m;
  m.ate_rmse = Rmse(m.position_errors);
  m.ate_mean = sum / n;
  m.ate_median = Median(m.position_errors);
  m.rotation_error_mean_deg = std::accumulate(m.rotation_errors_deg.begin(), m.rotation_errors_deg.end(), 0.0) / n;
  m.rotation_error_median_deg = Median(m.rotation_errors_deg);
  std::vector<double> tc, rc, ta, ra;
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j) {
      const Pose G = gt[i].Inverse() * gt[j];
      const Pose P = al[i].Inverse() * al[j];
      const Pose E = G.Inverse() * P;
      const double t = E.t.norm(), r = RotationAngleDeg(E.R, Eigen::Matrix3d::Identity());
      ta.push_back(t);
      ra.push_back(r);
      if (j == i + 1) { tc.push_back(t); rc.push_back(r); }
    }
  m.rpe_trans_consecutive = Rmse(tc);
  m.rpe_rot_consecutive_deg = Rmse(rc);
  m.rpe_trans_all = Rmse(ta);
  m.rpe_rot_all_deg = Rmse(ra);
  return m;
}

DepthMetrics EvaluateDepth(const std::vector<cv::Mat>& pred, const std::vector<cv::Mat>& gt, bool with_shift, double delta_threshold) {
  DepthMetrics m;
  std::vector<double> p, g;
  size_t gt_valid = 0;
  for (size_t f = 0; f < std::min(pred.size(), gt.size()); ++f) {
    for (int y = 0; y < gt[f].rows; ++y)
      for (int x = 0; x < gt[f].cols; ++x) {
        const float gv = gt[f].at<float>(y, x);
        if (!(gv > 0) || !std::isfinite(gv)) continue;
        ++gt_valid;
        const float pv = pred[f].at<float>(y, x);
        if (!(pv > 0) || !std::isfinite(pv)) continue;
        p.push_back(pv);
        g.push_back(gv);
      }
  }
  m.pixels = p.size();
  m.coverage = gt_valid ? double(p.size()) / gt_valid : 0;
  if (p.empty()) return m;
  if (with_shift) {
    double sp = 0, sg = 0, spp = 0, spg = 0;
    for (size_t i = 0; i < p.size(); ++i) { sp += p[i]; sg += g[i]; spp += p[i] * p[i]; spg += p[i] * g[i]; }
    const double n = double(p.size()), den = n * spp - sp * sp;
    m.scale = den != 0 ? (n * spg - sp * sg) / den : 1.0;
    m.shift = (sg - m.scale * sp) / n;
  } else {
    std::vector<double> r(p.size());
    for (size_t i = 0; i < p.size(); ++i) r[i] = g[i] / p[i];
    m.scale = Median(r);
  }
  double rel = 0;
  size_t good = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    const double v = m.scale * p[i] + m.shift;
    rel += std::abs(v - g[i]) / g[i];
    if (v > 0 && std::max(v / g[i], g[i] / v) < delta_threshold) ++good;
  }
  m.abs_rel = rel / p.size();
  m.delta = double(good) / p.size();
  return m;
}

PointmapMetrics EvaluatePointmaps(const std::vector<cv::Mat>& pred, const std::vector<cv::Mat>& gt, bool with_shift, double threshold) {
  PointmapMetrics m;
  double rel_sum = 0;
  size_t good = 0;
  for (size_t f = 0; f < std::min(pred.size(), gt.size()); ++f) {
    std::vector<Eigen::Vector3d> P, G;
    for (int y = 0; y < gt[f].rows; ++y)
      for (int x = 0; x < gt[f].cols; ++x) {
        const cv::Vec3f gv = gt[f].at<cv::Vec3f>(y, x), pv = pred[f].at<cv::Vec3f>(y, x);
        if (!(gv[2] > 0) || !std::isfinite(pv[0]) || !(pv[2] > 0)) continue;
        P.emplace_back(pv[0], pv[1], pv[2]);
        G.emplace_back(gv[0], gv[1], gv[2]);
      }
    if (P.empty()) continue;
    // Scale (and, as MoGe's affine-invariant protocol, a 3D shift) minimising
    // sum w |s p + t - g|^2 with w = 1/|g| (relative error weighting).
    double s = 1;
    Eigen::Vector3d tshift = Eigen::Vector3d::Zero();
    {
      double sw = 0;
      Eigen::Vector3d pm = Eigen::Vector3d::Zero(), gm = Eigen::Vector3d::Zero();
      std::vector<double> w(P.size());
      for (size_t i = 0; i < P.size(); ++i) {
        w[i] = 1.0 / std::max(1e-9, G[i].norm());
        sw += w[i];
        pm += w[i] * P[i];
        gm += w[i] * G[i];
      }
      if (!with_shift) { pm.setZero(); gm.setZero(); } else { pm /= sw; gm /= sw; }
      double num = 0, den = 0;
      for (size_t i = 0; i < P.size(); ++i) {
        num += w[i] * (P[i] - pm).dot(G[i] - gm);
        den += w[i] * (P[i] - pm).squaredNorm();
      }
      s = den > 0 ? num / den : 1.0;
      if (with_shift) tshift = gm - s * pm;
    }
    for (size_t i = 0; i < P.size(); ++i) {
      const Eigen::Vector3d q = s * P[i] + tshift;
      const double r = (q - G[i]).norm() / G[i].norm();
      rel_sum += r;
      good += r < threshold;
    }
    m.pixels += P.size();
  }
  if (m.pixels) {
    m.rel = rel_sum / m.pixels;
    m.delta = double(good) / m.pixels;
  }
  return m;
}

CloudMetrics EvaluateClouds(const PointCloud& pred, const PointCloud& gt, double thr) {
  CloudMetrics m;
  m.threshold = thr;
  if (pred.size() == 0 || gt.size() == 0) return m;
  NearestNeighbours nn_gt(gt.points), nn_pred(pred.points);
  std::vector<double> acc(pred.size()), comp(gt.size());
  double nc_sum = 0;
  size_t nc_n = 0;
  m.accuracy_distances.resize(pred.size());
#pragma omp parallel for reduction(+ : nc_sum, nc_n) schedule(static)
  for (long i = 0; i < long(pred.size()); ++i) {
    float d = 0;
    const int j = nn_gt.Nearest(pred.points[i], &d);
    acc[i] = d;
    m.accuracy_distances[i] = d;
    if (j >= 0 && pred.HasNormals() && gt.HasNormals()) {
      nc_sum += std::abs(pred.normals[i].normalized().dot(gt.normals[j].normalized()));
      ++nc_n;
    }
  }
#pragma omp parallel for reduction(+ : nc_sum, nc_n) schedule(static)
  for (long i = 0; i < long(gt.size()); ++i) {
    float d = 0;
    const int j = nn_pred.Nearest(gt.points[i], &d);
    comp[i] = d;
    if (j >= 0 && pred.HasNormals() && gt.HasNormals()) {
      nc_sum += std::abs(gt.normals[i].normalized().dot(pred.normals[j].normalized()));
      ++nc_n;
    }
  }
  m.accuracy_mean = std::accumulate(acc.begin(), acc.end(), 0.0) / acc.size();
  m.completeness_mean = std::accumulate(comp.begin(), comp.end(), 0.0) / comp.size();
  m.accuracy_median = Median(acc);
  m.completeness_median = Median(comp);
  m.chamfer = 0.5 * (m.accuracy_mean + m.completeness_mean);
  m.normal_consistency = nc_n ? nc_sum / nc_n : 0;
  size_t pa = 0, rc = 0;
  for (double d : acc) pa += d < thr;
  for (double d : comp) rc += d < thr;
  m.precision = double(pa) / acc.size();
  m.recall = double(rc) / comp.size();
  m.fscore = m.precision + m.recall > 0 ? 2 * m.precision * m.recall / (m.precision + m.recall) : 0;
  return m;
}

}  // namespace dage
