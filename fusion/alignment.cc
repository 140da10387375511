#include "fusion/alignment.h"

#include <Eigen/Geometry>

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

}  // namespace dage
