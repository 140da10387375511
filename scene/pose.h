// Camera-to-world rigid transform in OpenCV axes (x right, y down, z forward).
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/SVD>

namespace dage {

struct Pose {
  // Rotation and translation mapping camera coordinates to world coordinates:
  // X_world = R * X_cam + t. t is therefore the camera centre in the world.
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();

  static Pose FromMatrix(const Eigen::Matrix4d& m) {
    Pose p;
    p.R = m.topLeftCorner<3, 3>();
    p.t = m.topRightCorner<3, 1>();
    return p;
  }
  // Builds a camera-to-world pose from a world-to-camera (R_wc, t_wc): X_cam = R_wc X_world + t_wc.
  static Pose FromWorldToCamera(const Eigen::Matrix3d& R_wc, const Eigen::Vector3d& t_wc) {
    Pose p;
    p.R = R_wc.transpose();
    p.t = -R_wc.transpose() * t_wc;
    return p;
  }
  Eigen::Matrix4d Matrix() const {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = R;
    m.topRightCorner<3, 1>() = t;
    return m;
  }
  Pose Inverse() const {
    Pose p;
    p.R = R.transpose();
    p.t = -R.transpose() * t;
    return p;
  }
  // World-to-camera rotation and translation (the COLMAP convention).
  Eigen::Matrix3d RotationWorldToCamera() const { return R.transpose(); }
  Eigen::Vector3d TranslationWorldToCamera() const { return -R.transpose() * t; }
  Eigen::Vector3d Centre() const { return t; }
  Eigen::Vector3d CameraToWorld(const Eigen::Vector3d& x) const { return R * x + t; }
  Eigen::Vector3d WorldToCamera(const Eigen::Vector3d& x) const { return R.transpose() * (x - t); }
  Pose operator*(const Pose& o) const {
    Pose p;
    p.R = R * o.R;
    p.t = R * o.t + t;
    return p;
  }
};

// Nearest rotation (SVD) to a nearly orthonormal matrix, e.g. poses stored with few digits.
inline Eigen::Matrix3d NearestRotation(const Eigen::Matrix3d& m) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d r = svd.matrixU() * svd.matrixV().transpose();
  if (r.determinant() < 0) {
    Eigen::Matrix3d u = svd.matrixU();
    u.col(2) *= -1;
    r = u * svd.matrixV().transpose();
  }
  return r;
}

// Angle in degrees of the relative rotation between two rotations.
inline double RotationAngleDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  const Eigen::Matrix3d d = a.transpose() * b;
  double c = (d.trace() - 1.0) / 2.0;
  c = std::max(-1.0, std::min(1.0, c));
  return std::acos(c) * 180.0 / M_PI;
}

}  // namespace dage
