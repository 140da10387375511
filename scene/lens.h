// Lens distortion of COLMAP's SIMPLE_RADIAL, RADIAL and OPENCV models, on normalised image
// coordinates (x = X/Z, y = Y/Z). All three are the OpenCV formula with some coefficients zero,
// so one set of four coefficients (k1, k2, p1, p2) describes each; the model says which are free.
#pragma once
#include <Eigen/Core>
#include <array>
#include <cmath>
#include <string>

namespace dage {

enum class DistortionModel { kNone, kSimpleRadial, kRadial, kOpenCV };

using LensCoefficients = std::array<double, 4>;  // k1, k2 (radial), p1, p2 (tangential)

// How many of (k1, k2, p1, p2) the model has, from the front.
inline int LensParameterCount(DistortionModel m) {
  switch (m) {
    case DistortionModel::kNone: return 0;
    case DistortionModel::kSimpleRadial: return 1;
    case DistortionModel::kRadial: return 2;
    case DistortionModel::kOpenCV: return 4;
  }
  return 0;
}

// COLMAP camera model names: SIMPLE_PINHOLE and PINHOLE have no lens. Throws std::invalid_argument
// for another name.
DistortionModel DistortionModelFromColmapName(const std::string& name);

// Distorted normalised coordinates of (x, y). Templated for Ceres' automatic derivatives.
template <typename T>
void DistortNormalized(const T* k, const T& x, const T& y, T* xd, T* yd) {
  const T x2 = x * x, y2 = y * y, xy = x * y, r2 = x2 + y2;
  const T radial = k[0] * r2 + k[1] * r2 * r2;
  *xd = x + x * radial + T(2) * k[2] * xy + k[3] * (r2 + T(2) * x2);
  *yd = y + y * radial + T(2) * k[3] * xy + k[2] * (r2 + T(2) * y2);
}

inline Eigen::Vector2d DistortNormalized(const LensCoefficients& k, const Eigen::Vector2d& x) {
  Eigen::Vector2d d;
  DistortNormalized(k.data(), x.x(), x.y(), &d.x(), &d.y());
  return d;
}

// The inverse: undistorted normalised coordinates whose distortion is (xd, yd). Newton's method
// from (xd, yd) with the exact 2x2 Jacobian; converges in a few steps for real lenses. Returns
// false when it does not converge (far outside the lens' valid field).
inline bool UndistortNormalized(const LensCoefficients& k, const Eigen::Vector2d& xd, Eigen::Vector2d* x) {
  Eigen::Vector2d u = xd;
  if (k[0] == 0 && k[1] == 0 && k[2] == 0 && k[3] == 0) {
    *x = u;
    return true;
  }
  for (int it = 0; it < 30; ++it) {
    const double px = u.x(), py = u.y(), r2 = px * px + py * py;
    const double radial = k[0] * r2 + k[1] * r2 * r2;
    const double dradial = k[0] + 2 * k[1] * r2;  // d radial / d r2
    const Eigen::Vector2d f = DistortNormalized(k, u) - xd;
    Eigen::Matrix2d J;
    J(0, 0) = 1 + radial + 2 * px * px * dradial + 2 * k[2] * py + 6 * k[3] * px;
    J(0, 1) = 2 * px * py * dradial + 2 * k[2] * px + 2 * k[3] * py;
    J(1, 0) = 2 * px * py * dradial + 2 * k[3] * py + 2 * k[2] * px;
    J(1, 1) = 1 + radial + 2 * py * py * dradial + 2 * k[3] * px + 6 * k[2] * py;
    const double det = J.determinant();
    if (!(std::abs(det) > 1e-12)) return false;
    const Eigen::Vector2d step = J.inverse() * f;
    u -= step;
    if (!u.allFinite()) return false;
    if (step.squaredNorm() < 1e-24) break;
  }
  *x = u;
  return (DistortNormalized(k, u) - xd).norm() < 1e-8;
}

}  // namespace dage
