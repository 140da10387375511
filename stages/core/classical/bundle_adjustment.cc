#include "stages/core/classical/bundle_adjustment.h"

#include <ceres/ceres.h>
#include <ceres/product_manifold.h>
#include <ceres/rotation.h>
#include <spdlog/spdlog.h>

#include <array>
#include <cmath>
#include <memory>

#include "stages/core/classical/reprojection_cost.h"

namespace dage {
namespace {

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
  // One parameter block per pose, quaternion (w, x, y, z) then translation: one block instead of
  // two halves the Schur complement's cell updates per observation.
  std::vector<std::array<double, 7>> poses(ni);
  std::vector<std::array<double, kCameraParams>> cams(r.cameras.size());
  for (int i = 0; i < ni; ++i) {
    const auto& q = r.images[i].q;
    poses[i] = {q.w(), q.x(), q.y(), q.z(), r.images[i].t.x(), r.images[i].t.y(), r.images[i].t.z()};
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
  ceres::ProductManifold<ceres::QuaternionManifold, ceres::EuclideanManifold<3>> pose_manifold;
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
      // The camera as parameters when any of it is refined; the focal alone as a one-value
      // block (the incremental mapper's adjustments before the lens and the principal point
      // are freed); else constants of the cost.
      if (camera_fixed(c)) {
        problem.AddResidualBlock(new ReprojectionCost(p.x(), p.y(), ReprojectionCost::Camera::kHeld, cams[c]), &loss, poses[o.frame].data(),
                                 tr.X.data());
      } else if (focal_only(c)) {
        problem.AddResidualBlock(new ReprojectionCost(p.x(), p.y(), ReprojectionCost::Camera::kFocalOnly, cams[c]), &loss, cams[c].data(),
                                 poses[o.frame].data(), tr.X.data());
      } else {
        problem.AddResidualBlock(new ReprojectionCost(p.x(), p.y(), ReprojectionCost::Camera::kFree, cams[c]), &loss, cams[c].data(),
                                 poses[o.frame].data(), tr.X.data());
      }
      used_img[o.frame] = 1;
      used_cam[c] = 1;
      ++rep.residuals;
    }
  }
  if (rep.residuals == 0) return rep;
  // The scale gauge: with one pose held, the model can still grow or shrink about that camera,
  // a direction the observations do not see, so a global adjustment would leave the scale to
  // wherever its steps drift (a metric model in the refine stage included). As COLMAP does, one
  // translation coordinate of a second camera is held: of the camera farthest from the held
  // one, the coordinate the scale moves most (best conditioned).
  int scale_image = -1, scale_coordinate = 0;
  if (!opt.fix_poses && opt.variable_images.empty() && fixed >= 0 && used_img[fixed]) {
    const Eigen::Vector3d c0 = r.images[fixed].Centre();
    double farthest = 0;
    for (int i = 0; i < ni; ++i) {
      if (!used_img[i] || i == fixed) continue;
      const double d = (r.images[i].Centre() - c0).norm();
      if (d > farthest) farthest = d, scale_image = i;
    }
    if (scale_image >= 0) {
      // t = -R C: scaling the centres about c0 moves t along -R (C - c0).
      const Eigen::Vector3d dt = r.images[scale_image].q * (r.images[scale_image].Centre() - c0);
      dt.cwiseAbs().maxCoeff(&scale_coordinate);
    }
  }
  ceres::ProductManifold<ceres::QuaternionManifold, ceres::SubsetManifold> scale_pose_manifold(ceres::QuaternionManifold(),
                                                                                              ceres::SubsetManifold(3, {scale_coordinate}));
  for (int i = 0; i < ni; ++i) {
    if (!used_img[i]) continue;
    if (i == scale_image)
      problem.SetManifold(poses[i].data(), &scale_pose_manifold);
    else
      problem.SetManifold(poses[i].data(), &pose_manifold);
    const bool variable = !opt.fix_poses && (opt.variable_images.empty() || opt.variable_images.count(i)) && i != fixed;
    if (!variable) problem.SetParameterBlockConstant(poses[i].data());
  }
  for (size_t c = 0; c < cams.size(); ++c) {
    // A held camera is not a parameter block of the problem at all (ReprojectionCost::Camera::kHeld).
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
  so.function_tolerance = opt.function_tolerance;
  so.gradient_tolerance = 1e-10;
  so.parameter_tolerance = 1e-9;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  for (int i = 0; i < ni; ++i) {
    const auto& pose = poses[i];
    r.images[i].q = Eigen::Quaterniond(pose[0], pose[1], pose[2], pose[3]).normalized();
    r.images[i].t = {pose[4], pose[5], pose[6]};
  }
  for (size_t c = 0; c < cams.size(); ++c) {
    r.cameras[c].f = cams[c][0];
    r.cameras[c].cx = cams[c][1];
    r.cameras[c].cy = cams[c][2];
    for (int k = 0; k < 4; ++k) r.cameras[c].lens[k] = cams[c][3 + k];
  }
  r.UpdateUndistorted();
  rep.final_rmse_px = Rmse(r, nullptr);
  spdlog::debug("bundle: {} residuals, {} iterations ({} successful, {}), {:.2f} s, RMSE {:.4f} -> {:.4f} px", rep.residuals,
                summary.iterations.size(), summary.num_successful_steps, ceres::TerminationTypeToString(summary.termination_type),
                summary.total_time_in_seconds, rep.initial_rmse_px, rep.final_rmse_px);
  return rep;
}

}  // namespace dage
