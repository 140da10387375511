// Umeyama least-squares similarity (Sim(3)) or rigid (SE(3)) alignment of corresponding points.
#pragma once
#include <Eigen/Core>
#include <vector>

namespace dage {

struct Sim3 {
  double s = 1.0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector3d operator()(const Eigen::Vector3d& x) const { return s * R * x + t; }
  Sim3 Inverse() const {
    Sim3 o;
    o.s = 1.0 / s;
    o.R = R.transpose();
    o.t = -o.s * (o.R * t);
    return o;
  }
};

// Finds T minimising sum |dst_i - T(src_i)|^2. with_scale=false gives SE(3) (s = 1).
// Needs at least 3 non-collinear points; returns identity otherwise.
Sim3 Umeyama(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst, bool with_scale);

}  // namespace dage
