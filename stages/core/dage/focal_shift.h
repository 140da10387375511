// MoGe's focal/shift recovery: on a 64x64 nearest-downsampled grid of valid points, the z shift
// minimising sum |f * xy / (z + shift) - uv|^2 (f in closed form for any shift) by a 1-D
// Levenberg-Marquardt from 0 with MINPACK's stopping rule (ftol 1e-3), then the focal, relative
// to half the image diagonal. No torch here: plain arrays in, numbers out.
#pragma once
#include <cmath>
#include <vector>

namespace dage::net {

struct FocalShift {
  double focal = 0, shift = 0;
  int evaluations = 0;
};

// uv: (M, 2) view-plane coordinates, xyz: (M, 3) points, both row-major.
FocalShift SolveFocalShift(const std::vector<float>& uv, const std::vector<float>& xyz);

// The focal is known (relative to half the diagonal, as get_intrinsics' fov_x branch computes
// it): only the shift is solved (MoGe's solve_optimal_shift).
FocalShift SolveShift(const std::vector<float>& uv, const std::vector<float>& xyz, float focal);

// The focal relative to half the image diagonal of a focal length fx in pixels of a W x H image
// (a / sqrt(1 + a^2) / tan(fov_x / 2) with a = W / H and tan(fov_x / 2) = W / (2 fx)).
inline double RelativeFocal(double fx_px, double width, double height) { return 2.0 * fx_px / std::sqrt(width * width + height * height); }

// Normalised intrinsics from the focal (relative to half the diagonal) and the aspect W/H:
// fx = f/2 * sqrt(1 + a^2) / a, fy = f/2 * sqrt(1 + a^2), cx = cy = 0.5.
void NormalisedIntrinsics(double focal, double aspect, double* fx, double* fy);

}  // namespace dage::net
