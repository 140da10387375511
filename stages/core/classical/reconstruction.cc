#include "stages/core/classical/reconstruction.h"

#include <Eigen/Dense>
#include <cmath>

namespace dage {

Eigen::Vector2d ProjectPoint(const SfmReconstruction& r, int image, const Eigen::Vector3d& X, double* z) {
  const SfmImage& im = r.images[image];
  const SfmCamera& c = r.cameras[im.camera];
  const Eigen::Vector3d xc = im.q * X + im.t;
  if (z) *z = xc.z();
  return c.Project(xc);
}

Intrinsics SfmCamera::ToIntrinsics(int w, int h) const {
  Intrinsics in = Intrinsics::FromFocal(w, h, f);
  in.cx = cx;
  in.cy = cy;
  in.distortion = model;
  in.distortion_params.assign(lens.begin(), lens.begin() + LensParameterCount(model));
  return in;
}

SfmCamera SfmCamera::FromIntrinsics(const Intrinsics& in) {
  SfmCamera c;
  c.f = 0.5 * (in.fx + in.fy);
  c.cx = in.cx;
  c.cy = in.cy;
  c.model = in.distortion;
  c.lens = in.Lens();
  return c;
}

void SfmReconstruction::UpdateUndistorted() {
  undistorted.resize(keypoints.size());
  for (size_t i = 0; i < keypoints.size(); ++i) {
    const SfmCamera& c = cameras[images[i].camera];
    if (!c.HasLens()) {
      undistorted[i] = keypoints[i];
      continue;
    }
    undistorted[i].resize(keypoints[i].size());
    for (size_t k = 0; k < keypoints[i].size(); ++k) undistorted[i][k] = c.Undistort(keypoints[i][k]);
  }
}

bool TriangulateDlt(const SfmReconstruction& r, const std::vector<TrackElement>& obs, Eigen::Vector3d* X) {
  if (obs.size() < 2) return false;
  Eigen::MatrixXd A(2 * obs.size(), 4);
  for (size_t k = 0; k < obs.size(); ++k) {
    const SfmImage& im = r.images[obs[k].frame];
    const SfmCamera& c = r.cameras[im.camera];
    const Eigen::Vector2d& p = r.undistorted[obs[k].frame][obs[k].keypoint];
    // Normalised image coordinates keep the system well conditioned.
    const double x = (p.x() - c.cx) / c.f, y = (p.y() - c.cy) / c.f;
    Eigen::Matrix<double, 3, 4> P;
    P.leftCols<3>() = im.q.toRotationMatrix();
    P.col(3) = im.t;
    A.row(2 * k) = x * P.row(2) - P.row(0);
    A.row(2 * k + 1) = y * P.row(2) - P.row(1);
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d h = svd.matrixV().col(3);
  if (std::abs(h(3)) < 1e-14) return false;
  *X = h.head<3>() / h(3);
  return X->allFinite();
}

double MaxTriangulationAngleDeg(const SfmReconstruction& r, const std::vector<TrackElement>& obs, const Eigen::Vector3d& X) {
  double best = 0;
  std::vector<Eigen::Vector3d> rays;
  for (const auto& o : obs) rays.push_back((X - r.images[o.frame].Centre()).normalized());
  for (size_t a = 0; a < rays.size(); ++a)
    for (size_t b = a + 1; b < rays.size(); ++b) {
      const double c = std::clamp(rays[a].dot(rays[b]), -1.0, 1.0);
      best = std::max(best, std::acos(c) * 180.0 / M_PI);
    }
  return best;
}

}  // namespace dage
