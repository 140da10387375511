// The inner kernel of PatchMatch's photometric cost: the reference window's normalised
// cross-correlation with a source image warped by a plane-induced homography.
//
// The reference side is prepared once per pixel (RefWindow): normalised bilateral weights w_k and
// a_k = w_k (r_k - mean_r) / std_r, so that per hypothesis only the source side is summed:
//   NCC = sum_k a_k s_k / sqrt(sum_k w_k s_k^2 - (sum_k w_k s_k)^2),
// which equals the weighted NCC because sum_k w_k (r_k - mean_r) = 0. The window's samples are
// laid out as a fixed-length array (padded with zero weights) so the loop vectorises; there is a
// portable version and an AVX2+FMA one with gathers, picked at run time.
#pragma once
#include <cstddef>

namespace dage {

// Window samples are padded to a multiple of this (zero weights), for whole SIMD lanes.
constexpr int kNccLanes = 8;

// A source image prepared for bilinear sampling: per pixel (x, y) its four taps
// (x, y), (x+1, y), (x, y+1), (x+1, y+1) side by side (the last column and row replicated), so
// that one 16-byte load fetches a sample's neighbourhood. Row stride w.
struct SourcePlane {
  int w = 0, h = 0;
  const float* quad = nullptr;  // 4 * w * h floats, 16-byte aligned
};

// The plane-induced homography evaluated across the window: the source pixel of offset (dx, dy)
// is (b + dx * ex + dy * ey) in homogeneous coordinates.
struct WarpedWindow {
  float bx, by, bz;  // H * (x, y, 1)
  float ex, ey, ez;  // H's first column
  float fx, fy, fz;  // H's second column
};

// The reference window of one pixel: n samples (a multiple of kNccLanes), their offsets and the
// prepared weights. Samples outside the reference image have zero weight.
struct RefWindowView {
  int n = 0;
  const float* dx = nullptr;
  const float* dy = nullptr;
  const float* w = nullptr;
  const float* a = nullptr;
};

// 1 - NCC in [0, 2]; 2 when the source variance vanishes. Source coordinates are clamped to the
// image (the caller checks that the window's centre and corners land inside, in front).
// Dispatches at run time: AVX2+FMA where the CPU has it, else the portable loop.
float WindowNccCost(const RefWindowView& ref, const WarpedWindow& warp, const SourcePlane& src);
// The portable loop alone (tests compare both) and which one WindowNccCost uses.
float WindowNccCostPortable(const RefWindowView& ref, const WarpedWindow& warp, const SourcePlane& src);
bool WindowNccUsesAvx2();

}  // namespace dage
