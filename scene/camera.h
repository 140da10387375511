// Pinhole intrinsics at a stated resolution, with optional distortion for import/export.
#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

#include "scene/lens.h"

namespace dage {

// Pixel convention inside dage: OpenCV's, the centre of the top-left pixel is (0, 0).
// COLMAP puts that centre at (0.5, 0.5); export/ converts.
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

  // Distortion coefficients (k1, k2, p1, p2), zero where the model has none.
  LensCoefficients Lens() const {
    LensCoefficients k{0, 0, 0, 0};
    for (size_t i = 0; i < distortion_params.size() && i < 4; ++i) k[i] = distortion_params[i];
    return k;
  }
  bool HasDistortion() const {
    for (double d : distortion_params)
      if (d != 0) return true;
    return false;
  }
  // The same camera without its lens (what an undistorted image of it is).
  Intrinsics Pinhole() const {
    Intrinsics p = *this;
    p.distortion = DistortionModel::kNone;
    p.distortion_params.clear();
    return p;
  }
  // Pixel of camera point x through the lens; Project() leaves the lens out.
  Eigen::Vector2d ProjectWithLens(const Eigen::Vector3d& x) const {
    const Eigen::Vector2d d = DistortNormalized(Lens(), Eigen::Vector2d(x.x() / x.z(), x.y() / x.z()));
    return {fx * d.x() + cx, fy * d.y() + cy};
  }
  // False where the lens folds back (its radial mapping stops growing, far outside the field of
  // view of a barrel lens): points there would land on pixels that see something else.
  bool InLensField(const Eigen::Vector3d& x) const {
    if (!HasDistortion()) return true;
    const LensCoefficients k = Lens();
    const double r2 = (x.x() * x.x() + x.y() * x.y()) / (x.z() * x.z());
    return 1 + 3 * k[0] * r2 + 5 * k[1] * r2 * r2 > 0;
  }
  // Ray (z = 1) of pixel (u, v) through the lens; NaN where the lens model cannot be inverted.
  Eigen::Vector3d UnprojectWithLens(double u, double v) const {
    Eigen::Vector2d x;
    if (!UndistortNormalized(Lens(), Eigen::Vector2d((u - cx) / fx, (v - cy) / fy), &x)) return Eigen::Vector3d::Constant(NAN);
    return {x.x(), x.y(), 1.0};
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
