// The bundle adjustment's residual: one observed keypoint against the projection of its 3D
// point through the camera's pose (unit quaternion w, x, y, z and translation, world to
// camera), pinhole intrinsics (f, cx, cy) and lens (k1, k2, p1, p2 of scene/lens.h).
//
// Two forms of the same arithmetic: ReprojectionResidual, templated (the reference, and what
// automatic differentiation would evaluate), and ReprojectionCost, a Ceres cost function with
// hand-written derivatives. Automatic differentiation carried 17 dual numbers through every
// operation and was the largest share of a bundle adjustment's time; the derivatives below are
// a few dozen multiplications. The residual values come from the same templated code on plain
// doubles; tests check the derivatives against automatic differentiation.
#pragma once
#include <ceres/cost_function.h>
#include <ceres/rotation.h>

#include <array>

#include "scene/lens.h"

namespace dage {

constexpr int kCameraParams = 7;  // f, cx, cy, k1, k2, p1, p2
using CameraParams = std::array<double, kCameraParams>;

// The residual of camera point p (camera coordinates) against the keypoint (u, v).
template <typename T>
void CameraPointResidual(const T* cam, const T* p, double u, double v, T* res) {
  // The pinhole projection plus the lens' displacement: with no lens the displacement is an
  // exact zero, so the residuals are bit for bit those of the pinhole model (results do not
  // move for cameras without a lens).
  const T xn = p[0] / p[2], yn = p[1] / p[2];
  T xd, yd;
  DistortNormalized(cam + 3, xn, yn, &xd, &yd);
  res[0] = cam[0] * p[0] / p[2] + cam[1] - T(u) + cam[0] * (xd - xn);
  res[1] = cam[0] * p[1] / p[2] + cam[2] - T(v) + cam[0] * (yd - yn);
}

template <typename T>
bool ReprojectionResidual(const T* cam, const T* q, const T* t, const T* X, double u, double v, T* res) {
  T p[3];
  ceres::QuaternionRotatePoint(q, X, p);  // q stored w, x, y, z
  p[0] += t[0]; p[1] += t[1]; p[2] += t[2];
  CameraPointResidual(cam, p, u, v, res);
  return true;
}

// Parameter blocks by camera mode: kFree (camera[7], pose[7], X[3]); kFocalOnly (f[1], pose,
// X), the other intrinsics constants of the cost; kHeld (pose, X), the whole camera constant. A
// held value is not a parameter block at all, so the solver carries no derivative for it. The
// pose block is q (w, x, y, z) then t.
class ReprojectionCost : public ceres::CostFunction {
 public:
  enum class Camera { kFree, kFocalOnly, kHeld };
  ReprojectionCost(double u, double v, Camera mode, const CameraParams& camera) : u_(u), v_(v), mode_(mode), camera_(camera) {
    set_num_residuals(2);
    auto* sizes = mutable_parameter_block_sizes();
    if (mode == Camera::kFree) sizes->push_back(kCameraParams);
    if (mode == Camera::kFocalOnly) sizes->push_back(1);
    sizes->insert(sizes->end(), {7, 3});
  }

  bool Evaluate(double const* const* params, double* res, double** jacobians) const override {
    int b = 0;
    CameraParams c = camera_;
    if (mode_ == Camera::kFree) std::copy(params[0], params[0] + kCameraParams, c.begin());
    if (mode_ == Camera::kFocalOnly) c[0] = params[0][0];
    if (mode_ != Camera::kHeld) ++b;
    const double* q = params[b];
    const double* t = params[b] + 4;
    const double* X = params[b + 1];
    // Camera point p = R X + t, R the rotation of q / |q| (QuaternionRotatePoint normalises):
    // the arithmetic of ReprojectionResidual, with R X kept for the derivatives.
    double rx[3];
    ceres::QuaternionRotatePoint(q, X, rx);
    const double p[3] = {rx[0] + t[0], rx[1] + t[1], rx[2] + t[2]};
    CameraPointResidual(c.data(), p, u_, v_, res);
    if (!jacobians) return true;

    const double iz = 1.0 / p[2], x = p[0] * iz, y = p[1] * iz;
    // Lens: d(xd, yd) / d(x, y), symmetric, and d(xd, yd) / d(k1, k2, p1, p2).
    const double k1 = c[3], k2 = c[4], p1 = c[5], p2 = c[6];
    const double x2 = x * x, y2 = y * y, xy = x * y, r2 = x2 + y2;
    const double radial = k1 * r2 + k2 * r2 * r2, dradial = 2.0 * (k1 + 2.0 * k2 * r2);  // d radial / d r2, times 2
    const double dxx = 1.0 + radial + x2 * dradial + 2.0 * p1 * y + 6.0 * p2 * x;
    const double dxy = xy * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
    const double dyy = 1.0 + radial + y2 * dradial + 2.0 * p2 * x + 6.0 * p1 * y;
    const double f = c[0];
    // d res / d p (2 x 3) = f * J_lens * d(x, y) / d p.
    const double fz = f * iz;
    const double A[2][3] = {{fz * dxx, fz * dxy, -fz * (dxx * x + dxy * y)}, {fz * dxy, fz * dyy, -fz * (dxy * x + dyy * y)}};

    // d res / d f: the distorted point (written as the residual's pinhole term plus the lens').
    double xd = 0, yd = 0;
    if (mode_ != Camera::kHeld && jacobians[0]) DistortNormalized(c.data() + 3, x, y, &xd, &yd);
    if (mode_ == Camera::kFree && jacobians[0]) {
      double* J = jacobians[0];
      const double lens_x[4] = {x * r2, x * r2 * r2, 2.0 * xy, r2 + 2.0 * x2};
      const double lens_y[4] = {y * r2, y * r2 * r2, r2 + 2.0 * y2, 2.0 * xy};
      J[0] = x + (xd - x); J[1] = 1; J[2] = 0;
      J[7] = y + (yd - y); J[8] = 0; J[9] = 1;
      for (int k = 0; k < 4; ++k) {
        J[3 + k] = f * lens_x[k];
        J[10 + k] = f * lens_y[k];
      }
    }
    if (mode_ == Camera::kFocalOnly && jacobians[0]) {
      jacobians[0][0] = x + (xd - x);
      jacobians[0][1] = y + (yd - y);
    }
    const double w = q[0], v[3] = {q[1], q[2], q[3]};
    const double s = w * w + v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    if (double* Jpose = jacobians[b]) {
      // R X = g(q) / |q|^2 with g(q) = (w^2 - v.v) X + 2 (v.X) v + 2 w (v x X), homogeneous of
      // degree 2, equal to QuaternionRotatePoint everywhere (q != 0), so its derivative is:
      // d(RX)/dq = (dg/dq - 2 (R X) q^T) / |q|^2.
      const double vX = v[0] * X[0] + v[1] * X[1] + v[2] * X[2];
      const double vxX[3] = {v[1] * X[2] - v[2] * X[1], v[2] * X[0] - v[0] * X[2], v[0] * X[1] - v[1] * X[0]};
      double dg[3][4];
      for (int i = 0; i < 3; ++i) {
        dg[i][0] = 2.0 * w * X[i] + 2.0 * vxX[i];
        for (int j = 0; j < 3; ++j) dg[i][1 + j] = -2.0 * X[i] * v[j] + 2.0 * (i == j ? vX : 0.0) + 2.0 * v[i] * X[j];
      }
      // -2 w [X]x
      dg[0][2] += 2.0 * w * X[2]; dg[0][3] -= 2.0 * w * X[1];
      dg[1][1] -= 2.0 * w * X[2]; dg[1][3] += 2.0 * w * X[0];
      dg[2][1] += 2.0 * w * X[1]; dg[2][2] -= 2.0 * w * X[0];
      const double qv[4] = {w, v[0], v[1], v[2]};
      double dp[3][4];
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 4; ++j) dp[i][j] = (dg[i][j] - 2.0 * rx[i] * qv[j]) / s;
      for (int r = 0; r < 2; ++r)
        for (int j = 0; j < 4; ++j) Jpose[r * 7 + j] = A[r][0] * dp[0][j] + A[r][1] * dp[1][j] + A[r][2] * dp[2][j];
      // d p / d t = I.
      for (int r = 0; r < 2; ++r)
        for (int j = 0; j < 3; ++j) Jpose[r * 7 + 4 + j] = A[r][j];
    }
    if (double* JX = jacobians[b + 1]) {
      // R = ((w^2 - v.v) I + 2 v v^T + 2 w [v]x) / |q|^2.
      const double d = w * w - v[0] * v[0] - v[1] * v[1] - v[2] * v[2];
      double R[3][3];
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) R[i][j] = (i == j ? d : 0.0) + 2.0 * v[i] * v[j];
      R[0][1] -= 2.0 * w * v[2]; R[0][2] += 2.0 * w * v[1];
      R[1][0] += 2.0 * w * v[2]; R[1][2] -= 2.0 * w * v[0];
      R[2][0] -= 2.0 * w * v[1]; R[2][1] += 2.0 * w * v[0];
      for (int r = 0; r < 2; ++r)
        for (int j = 0; j < 3; ++j) JX[r * 3 + j] = (A[r][0] * R[0][j] + A[r][1] * R[1][j] + A[r][2] * R[2][j]) / s;
    }
    return true;
  }

 private:
  double u_, v_;
  Camera mode_;
  CameraParams camera_;
};

}  // namespace dage
