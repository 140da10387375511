// Umeyama least-squares similarity (Sim(3)) or rigid (SE(3)) alignment of corresponding points.
#pragma once
#include <Eigen/Core>
#include <vector>

#include "scene/pose.h"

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
  // (this * o)(x) = this(o(x)).
  Sim3 operator*(const Sim3& o) const {
    Sim3 c;
    c.s = s * o.s;
    c.R = R * o.R;
    c.t = s * (R * o.t) + t;
    return c;
  }
};

// A camera-to-world pose carried by T into T's target frame (the camera's own axes are kept:
// a similarity scales the camera coordinates, which the pose does not hold).
inline Pose MovePose(const Sim3& T, const Pose& p) {
  Pose o;
  o.R = T.R * p.R;
  o.t = T(p.t);
  return o;
}

// Finds T minimising sum |dst_i - T(src_i)|^2. with_scale=false gives SE(3) (s = 1).
// Needs at least 3 non-collinear points; returns identity otherwise.
Sim3 Umeyama(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst, bool with_scale);

// Umeyama's closed form with a weight per pair: minimises sum w_i |dst_i - T(src_i)|^2.
// Pairs with w <= 0 are ignored; identity when fewer than 3 remain or they are collinear.
Sim3 WeightedUmeyama(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst, const std::vector<double>& weights,
                     bool with_scale);

struct RobustSim3Options {
  double huber_delta = 0.05;  // residual (in dst units) where the Huber loss turns linear
  int iterations = 10;        // IRLS rounds after the weighted closed-form start
};

struct RobustSim3Result {
  Sim3 transform;
  double rmse = 0;          // weighted RMS residual at the end (dst units)
  double median_residual = 0;  // median residual of the pairs (dst units)
  double inlier_share = 0;  // weighted share of pairs with a residual below huber_delta
  int pairs = 0;            // pairs with a positive weight
};

// Iteratively reweighted least squares with a Huber loss around WeightedUmeyama: each round
// multiplies the given weights by min(1, delta / residual) and solves the closed form again.
RobustSim3Result RobustSim3(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst, const std::vector<double>& weights,
                            bool with_scale, const RobustSim3Options& options);

}  // namespace dage
