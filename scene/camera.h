// Pinhole intrinsics at a stated resolution, with optional distortion for import/export.
#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

namespace dage {

// Pixel convention inside dage: OpenCV's, the centre of the top-left pixel is (0, 0).
// COLMAP puts that centre at (0.5, 0.5); export/ converts.
enum class DistortionModel { kNone, kSimpleRadial, kRadial, kOpenCV };

struct Intrinsics {
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  DistortionModel distortion = DistortionModel::kNone;
  // k1 (simple radial), k1 k2 (radial), k1 k2 p1 p2 (OpenCV).
  std::vector<double> distortion_params;

  bool Valid() const { return width > 0 && height > 0 && fx > 0 && fy > 0; }

  Eigen::Matrix3d K() const {
    Eigen::Matrix3d k = Eigen::Matrix3d::Identity();
    k(0, 0) = fx; k(1, 1) = fy; k(0, 2) = cx; k(1, 2) = cy;
    return k;
  }

  // The same camera sampled at another resolution: the image plane is scaled, pixel centres
  // move with it, so cx' = (cx + 0.5) * sx - 0.5 (exact for the pixel-centre convention above).
  Intrinsics Rescaled(int new_width, int new_height) const {
    Intrinsics r = *this;
    const double sx = double(new_width) / width, sy = double(new_height) / height;
    r.width = new_width; r.height = new_height;
    r.fx = fx * sx; r.fy = fy * sy;
    r.cx = (cx + 0.5) * sx - 0.5;
    r.cy = (cy + 0.5) * sy - 0.5;
    return r;
  }

  // This camera for w x h frames: rescaled when it states another width; a camera that states
  // none (width 0, as --intrinsics fx,fy,cx,cy) is taken to be at that size already.
  Intrinsics At(int w, int h) const {
    if (width != 0 && width != w) return Rescaled(w, h);
    Intrinsics r = *this;
    r.width = w;
    r.height = h;
    return r;
  }

  Eigen::Vector2d Project(const Eigen::Vector3d& x) const {
    return {fx * x.x() / x.z() + cx, fy * x.y() / x.z() + cy};
  }
  // Ray through pixel (u, v) with z = 1.
  Eigen::Vector3d Unproject(double u, double v) const {
    return {(u - cx) / fx, (v - cy) / fy, 1.0};
  }

  static Intrinsics FromFocal(int w, int h, double f) {
    Intrinsics in;
    in.width = w; in.height = h; in.fx = in.fy = f;
    in.cx = (w - 1) / 2.0; in.cy = (h - 1) / 2.0;
    return in;
  }
};

}  // namespace dage
