#include "fusion/alignment.h"

#include <Eigen/Dense>

namespace dage {

Sim3 Umeyama(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst, bool with_scale) {
  Sim3 T;
  const size_t n = std::min(src.size(), dst.size());
  if (n < 3) {
    if (n >= 1) T.t = dst[0] - src[0];
    return T;
  }
  Eigen::Vector3d ms = Eigen::Vector3d::Zero(), md = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) { ms += src[i]; md += dst[i]; }
  ms /= double(n);
  md /= double(n);
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  double var_s = 0;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d a = src[i] - ms, b = dst[i] - md;
    cov += b * a.transpose();
    var_s += a.squaredNorm();
  }
  cov /= double(n);
  var_s /= double(n);
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) S(2, 2) = -1;
  T.R = svd.matrixU() * S * svd.matrixV().transpose();
  T.s = with_scale && var_s > 0 ? (svd.singularValues().asDiagonal() * S).trace() / var_s : 1.0;
  T.t = md - T.s * T.R * ms;
  return T;
}

}  // namespace dage
