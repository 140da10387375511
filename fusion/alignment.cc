#include "fusion/alignment.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

namespace dage {

Sim3 Umeyama(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst, bool with_scale) {
  Sim3 T;
  const size_t n = std::min(src.size(), dst.size());
  if (n < 3) {
    if (n >= 1) T.t = dst[0] - src[0];
    return T;
  }
  Eigen::Matrix3Xd a(3, n), b(3, n);
  for (size_t i = 0; i < n; ++i) {
    a.col(i) = src[i];
    b.col(i) = dst[i];
  }
  // Eigen's implementation of Umeyama (1991): homogeneous [sR t; 0 1].
  const Eigen::Matrix4d M = Eigen::umeyama(a, b, with_scale);
  const Eigen::Matrix3d sR = M.topLeftCorner<3, 3>();
  T.s = with_scale ? std::cbrt(sR.determinant()) : 1.0;
  if (!(T.s > 0) || !std::isfinite(T.s)) return Sim3{};
  T.R = sR / T.s;
  T.t = M.topRightCorner<3, 1>();
  return T;
}

Sim3 WeightedUmeyama(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst, const std::vector<double>& weights,
                     bool with_scale) {
  const size_t n = std::min({src.size(), dst.size(), weights.size()});
  double wsum = 0;
  Eigen::Vector3d ma = Eigen::Vector3d::Zero(), mb = Eigen::Vector3d::Zero();
  int used = 0;
  for (size_t i = 0; i < n; ++i) {
    if (!(weights[i] > 0)) continue;
    wsum += weights[i];
    ma += weights[i] * src[i];
    mb += weights[i] * dst[i];
    ++used;
  }
  if (used < 3 || !(wsum > 0)) return Sim3{};
  ma /= wsum;
  mb /= wsum;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  double var_a = 0;
  for (size_t i = 0; i < n; ++i) {
    if (!(weights[i] > 0)) continue;
    const Eigen::Vector3d a = src[i] - ma, b = dst[i] - mb;
    cov += weights[i] * b * a.transpose();
    var_a += weights[i] * a.squaredNorm();
  }
  cov /= wsum;
  var_a /= wsum;
  if (!(var_a > 0)) return Sim3{};
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  // Collinear points leave a rotation about their line free.
  if (!(sv[1] > 1e-12 * std::max(1e-300, sv[0]))) return Sim3{};
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) S(2, 2) = -1;
  Sim3 T;
  T.R = svd.matrixU() * S * svd.matrixV().transpose();
  T.s = with_scale ? (sv.asDiagonal() * S).trace() / var_a : 1.0;
  if (!(T.s > 0) || !std::isfinite(T.s)) return Sim3{};
  T.t = mb - T.s * T.R * ma;
  return T;
}

RobustSim3Result RobustSim3(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst, const std::vector<double>& weights,
                            bool with_scale, const RobustSim3Options& opt) {
  RobustSim3Result r;
  const size_t n = std::min({src.size(), dst.size(), weights.size()});
  for (size_t i = 0; i < n; ++i) r.pairs += weights[i] > 0;
  r.transform = WeightedUmeyama(src, dst, weights, with_scale);
  std::vector<double> w(n);
  for (int it = 0; it < opt.iterations; ++it) {
    for (size_t i = 0; i < n; ++i) {
      const double e = (dst[i] - r.transform(src[i])).norm();
      w[i] = weights[i] > 0 ? weights[i] * (e > opt.huber_delta ? opt.huber_delta / e : 1.0) : 0.0;
    }
    r.transform = WeightedUmeyama(src, dst, w, with_scale);
  }
  double wsum = 0, e2 = 0, inl = 0;
  std::vector<double> errors;
  for (size_t i = 0; i < n; ++i) {
    if (!(weights[i] > 0)) continue;
    const double e = (dst[i] - r.transform(src[i])).norm();
    errors.push_back(e);
    wsum += weights[i];
    e2 += weights[i] * e * e;
    inl += e <= opt.huber_delta ? weights[i] : 0.0;
  }
  r.rmse = wsum > 0 ? std::sqrt(e2 / wsum) : 0.0;
  if (!errors.empty()) {
    std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
    r.median_residual = errors[errors.size() / 2];
  }
  r.inlier_share = wsum > 0 ? inl / wsum : 0.0;
  return r;
}

}  // namespace dage
