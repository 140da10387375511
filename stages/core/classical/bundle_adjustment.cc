#include "stages/core/classical/bundle_adjustment.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <array>
#include <cmath>
#include <memory>

namespace dage {
namespace {

constexpr int kCameraParams = 7;  // f, cx, cy, k1, k2, p1, p2

struct ReprojectionCost {
  ReprojectionCost(double u, double v) : u(u), v(v) {}
  template <typename T>
  bool operator()(const T* cam, const T* q, const T* t, const T* X, T* res) const {
    T p[3];
    ceres::QuaternionRotatePoint(q, X, p);  // q stored w, x, y, z
    p[0] += t[0]; p[1] += t[1]; p[2] += t[2];
    // cam: f, cx, cy, k1, k2, p1, p2. The pinhole projection plus the lens' displacement: with
    // no lens the displacement and its derivatives are exact zeros, so the residuals are bit for
    // bit those of the pinhole model (results do not move for cameras without a lens).
    const T xn = p[0] / p[2], yn = p[1] / p[2];
    T xd, yd;
    DistortNormalized(cam + 3, xn, yn, &xd, &yd);
    res[0] = cam[0] * p[0] / p[2] + cam[1] - T(u) + cam[0] * (xd - xn);
    res[1] = cam[0] * p[1] / p[2] + cam[2] - T(v) + cam[0] * (yd - yn);
    return true;
  }
  double u, v;
};

// The same residual with the camera's held intrinsics as constants of the functor, so automatic
// differentiation carries only the free parameters' derivatives (most of a bundle adjustment's
// time): with the whole camera held (given cameras, or nothing of it refined) 10 instead of 17;
// with only the focal refined (the incremental mapper's adjustments before the lens and the
// principal point are freed), the focal as a one-value block, 11. Same arithmetic as
// ReprojectionCost.
struct HeldCameraReprojectionCost {
  HeldCameraReprojectionCost(double u, double v, const std::array<double, kCameraParams>& cam) : u(u), v(v), cam(cam) {}
  template <typename T>
  bool operator()(const T* q, const T* t, const T* X, T* res) const {
    return Residual(T(cam[0]), q, t, X, res);
  }
  template <typename T>
  bool operator()(const T* f, const T* q, const T* t, const T* X, T* res) const {
    return Residual(f[0], q, t, X, res);
  }
  template <typename T>
  bool Residual(const T& f, const T* q, const T* t, const T* X, T* res) const {
    T c[kCameraParams];
    c[0] = f;
    for (int k = 1; k < kCameraParams; ++k) c[k] = T(cam[k]);
    return ReprojectionCost(u, v)(c, q, t, X, res);
  }
  double u, v;
  std::array<double, kCameraParams> cam;
};

// (cx, cy) - (cx0, cy0) in units of sigma: a principal point the observations do not pin down
// (a ring of cameras at one height trades cy for a common tilt) stays where it started.
struct PrincipalPointPrior {
  PrincipalPointPrior(double cx0, double cy0, double sigma) : cx0(cx0), cy0(cy0), sigma(sigma) {}
  template <typename T>
  bool operator()(const T* cam, T* res) const {
    res[0] = (cam[1] - T(cx0)) / T(sigma);
    res[1] = (cam[2] - T(cy0)) / T(sigma);
    return true;
  }
  double cx0, cy0, sigma;
};

double Rmse(const SfmReconstruction& r, int* count) {
  double s = 0;
  int n = 0;
  for (const auto& tr : r.tracks) {
    if (!tr.triangulated) continue;
    for (const auto& o : tr.observations) {
      double z;
      const Eigen::Vector2d e = ProjectPoint(r, o.frame, tr.X, &z) - r.keypoints[o.frame][o.keypoint];
      s += e.squaredNorm();
      ++n;
    }
  }
  if (count) *count = n;
  return n ? std::sqrt(s / n) : 0.0;
}

}  // namespace

BundleReport BundleAdjust(SfmReconstruction& r, const BundleOptions& opt) {
  BundleReport rep;
  rep.initial_rmse_px = Rmse(r, nullptr);
  const int ni = int(r.images.size());
  std::vector<std::array<double, 4>> qs(ni);
  std::vector<std::array<double, 3>> ts(ni);
  std::vector<std::array<double, kCameraParams>> cams(r.cameras.size());
  for (int i = 0; i < ni; ++i) {
    const auto& q = r.images[i].q;
    qs[i] = {q.w(), q.x(), q.y(), q.z()};
    ts[i] = {r.images[i].t.x(), r.images[i].t.y(), r.images[i].t.z()};
  }
  for (size_t c = 0; c < cams.size(); ++c) {
    const SfmCamera& k = r.cameras[c];
    cams[c] = {k.f, k.cx, k.cy, k.lens[0], k.lens[1], k.lens[2], k.lens[3]};
  }
  int fixed = opt.fixed_image;
  if (fixed < 0)
    for (int i = 0; i < ni && fixed < 0; ++i)
      if (r.images[i].registered) fixed = i;

  ceres::Problem::Options po;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  ceres::HuberLoss loss(opt.huber_px);
  ceres::QuaternionManifold qman;
  // Per camera, the parameters held: those not refined and the lens terms its model lacks.
  std::vector<std::vector<int>> held(cams.size());
  for (size_t c = 0; c < cams.size(); ++c) {
    if (!opt.refine_focal) held[c].push_back(0);
    if (!opt.refine_principal_point) held[c].insert(held[c].end(), {1, 2});
    const int free_lens = opt.refine_lens ? LensParameterCount(r.cameras[c].model) : 0;
    for (int k = free_lens; k < 4; ++k) held[c].push_back(3 + k);
  }
  auto camera_fixed = [&](int c) { return int(held[c].size()) == kCameraParams; };
  auto focal_only = [&](int c) { return int(held[c].size()) == kCameraParams - 1 && held[c].front() != 0; };
  std::vector<std::unique_ptr<ceres::SubsetManifold>> camera_manifolds;
  std::vector<char> used_img(ni, 0), used_cam(cams.size(), 0);
  for (auto& tr : r.tracks) {
    if (!tr.triangulated) continue;
    bool any_variable = opt.variable_images.empty() || opt.fix_poses;
    if (!any_variable)
      for (const auto& o : tr.observations) any_variable |= opt.variable_images.count(o.frame) > 0;
    if (!any_variable) continue;
    for (const auto& o : tr.observations) {
      const Eigen::Vector2d& p = r.keypoints[o.frame][o.keypoint];
      const int c = r.images[o.frame].camera;
      if (camera_fixed(c)) {
        auto* cost = new ceres::AutoDiffCostFunction<HeldCameraReprojectionCost, 2, 4, 3, 3>(new HeldCameraReprojectionCost(p.x(), p.y(), cams[c]));
        problem.AddResidualBlock(cost, &loss, qs[o.frame].data(), ts[o.frame].data(), tr.X.data());
      } else if (focal_only(c)) {
        // The block is the camera's first value: the focal.
        auto* cost = new ceres::AutoDiffCostFunction<HeldCameraReprojectionCost, 2, 1, 4, 3, 3>(new HeldCameraReprojectionCost(p.x(), p.y(), cams[c]));
        problem.AddResidualBlock(cost, &loss, cams[c].data(), qs[o.frame].data(), ts[o.frame].data(), tr.X.data());
      } else {
        auto* cost = new ceres::AutoDiffCostFunction<ReprojectionCost, 2, kCameraParams, 4, 3, 3>(new ReprojectionCost(p.x(), p.y()));
        problem.AddResidualBlock(cost, &loss, cams[c].data(), qs[o.frame].data(), ts[o.frame].data(), tr.X.data());
      }
      used_img[o.frame] = 1;
      used_cam[c] = 1;
      ++rep.residuals;
    }
  }
  if (rep.residuals == 0) return rep;
  for (int i = 0; i < ni; ++i) {
    if (!used_img[i]) continue;
    problem.SetManifold(qs[i].data(), &qman);
    const bool variable = !opt.fix_poses && (opt.variable_images.empty() || opt.variable_images.count(i)) && i != fixed;
    if (!variable) {
      problem.SetParameterBlockConstant(qs[i].data());
      problem.SetParameterBlockConstant(ts[i].data());
    }
  }
  for (size_t c = 0; c < cams.size(); ++c) {
    // A held camera is not a parameter block of the problem at all (see HeldCameraReprojectionCost).
    if (!used_cam[c] || camera_fixed(int(c))) continue;
    if (!held[c].empty() && !focal_only(int(c))) {
      camera_manifolds.push_back(std::make_unique<ceres::SubsetManifold>(kCameraParams, held[c]));
      problem.SetManifold(cams[c].data(), camera_manifolds.back().get());
    }
    if (opt.refine_principal_point && opt.principal_point_prior_px > 0)
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PrincipalPointPrior, 2, kCameraParams>(
                                   new PrincipalPointPrior(cams[c][1], cams[c][2], opt.principal_point_prior_px)),
                               nullptr, cams[c].data());
  }
  ceres::Solver::Options so;
  so.linear_solver_type = r.NumRegistered() <= 100 ? ceres::DENSE_SCHUR : ceres::SPARSE_SCHUR;
  // Only points free: the normal equations are block-diagonal (no camera block to keep for Schur).
  if (opt.fix_poses && !opt.refine_focal && !opt.refine_principal_point && !opt.refine_lens) so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.max_num_iterations = opt.max_iterations;
  so.num_threads = opt.num_threads;
  so.function_tolerance = 1e-7;
  so.gradient_tolerance = 1e-10;
  so.parameter_tolerance = 1e-9;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  for (int i = 0; i < ni; ++i) {
    r.images[i].q = Eigen::Quaterniond(qs[i][0], qs[i][1], qs[i][2], qs[i][3]).normalized();
    r.images[i].t = {ts[i][0], ts[i][1], ts[i][2]};
  }
  for (size_t c = 0; c < cams.size(); ++c) {
    r.cameras[c].f = cams[c][0];
    r.cameras[c].cx = cams[c][1];
    r.cameras[c].cy = cams[c][2];
    for (int k = 0; k < 4; ++k) r.cameras[c].lens[k] = cams[c][3 + k];
  }
  r.UpdateUndistorted();
  rep.final_rmse_px = Rmse(r, nullptr);
  return rep;
}

}  // namespace dage
