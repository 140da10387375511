// PatchMatch's filters: the multi-view consistency vote that turns depth maps into pointmaps,
// and the speckle filter.
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "stages/core/classical/patch_match.h"
#include "stages/core/classical/patch_match_internal.h"

namespace dage {

void ConsistencyVote(const std::vector<DepthNormalMap>& maps, const std::vector<Intrinsics>& intr, const PatchMatchOptions& opt, int r,
                     Prediction& pred) {
  const int n = int(pred.frames.size());
  {
    auto& fp = pred.frames[r];
    const Intrinsics& in = intr[r];
    fp.intrinsics = in;
    fp.points = cv::Mat(in.height, in.width, CV_32FC3, cv::Scalar::all(std::numeric_limits<float>::quiet_NaN()));
    fp.confidence = cv::Mat(in.height, in.width, CV_32F, cv::Scalar(0));
    const DepthNormalMap& m = maps[r];
    if (m.depth.empty()) return;
    const View rv = MakeView(fp, in);
    std::vector<int> others;
    for (int j = 0; j < n; ++j)
      if (j != r && pred.frames[j].registered && !maps[j].depth.empty()) others.push_back(j);
    std::vector<View> ov;
    for (int j : others) ov.push_back(MakeView(pred.frames[j], intr[j]));
#pragma omp parallel for schedule(dynamic, 8)
    for (int y = 0; y < in.height; ++y)
      for (int x = 0; x < in.width; ++x) {
        const size_t i = size_t(y) * in.width + x;
        const float d = m.depth[i];
        if (!(d > 0)) continue;
        const Eigen::Vector3d Xc = rv.Kinv * Eigen::Vector3d(x, y, 1) * d;
        const Eigen::Vector3d Xw = rv.R.transpose() * (Xc - rv.t);
        int consistent = 0;
        for (size_t q = 0; q < others.size(); ++q) {
          const View& v = ov[q];
          const DepthNormalMap& mj = maps[others[q]];
          const Eigen::Vector3d xs = v.R * Xw + v.t;
          if (xs.z() <= 0) continue;
          const Eigen::Vector3d ps = v.K * xs;
          const int us = int(std::lround(ps.x() / ps.z())), vs = int(std::lround(ps.y() / ps.z()));
          if (us < 0 || vs < 0 || us >= mj.width || vs >= mj.height) continue;
          const float ds = mj.depth[size_t(vs) * mj.width + us];
          if (!(ds > 0)) continue;
          const Eigen::Vector3d Xs = v.Kinv * Eigen::Vector3d(us, vs, 1) * ds;
          const Eigen::Vector3d back = rv.R * (v.R.transpose() * (Xs - v.t)) + rv.t;
          if (back.z() <= 0) continue;
          const Eigen::Vector3d pb = rv.K * back;
          const double reproj = std::hypot(pb.x() / pb.z() - x, pb.y() / pb.z() - y);
          const double rel = std::abs(back.z() - d) / d;
          if (reproj <= opt.geom_max_reproj_px && rel <= opt.geom_max_rel_depth) ++consistent;
        }
        if (consistent < opt.geom_min_consistent) continue;
        fp.points.at<cv::Vec3f>(y, x) = cv::Vec3f(float(Xc.x()), float(Xc.y()), float(Xc.z()));
        // Confidence: photometric agreement times the number of agreeing views.
        fp.confidence.at<float>(y, x) = std::max(0.f, 1.f - m.cost[i]) * float(consistent);
      }
    if (opt.speckle_max_area_px > 0) {
      const int area = std::max(1, int(std::lround(opt.speckle_max_area_px * double(in.width) * in.height / (640.0 * 480.0))));
      RemoveDepthSpeckles(fp.points, fp.confidence, area, opt.speckle_rel_depth);
    }
  }
}

// Drops connected regions of the depth map (4-neighbours whose depths agree within rel) smaller
// than max_area pixels: a wrong depth rarely agrees with its neighbours over a large area, so
// isolated islands are mostly errors (the speckle filter of stereo matchers, e.g. OpenCV's SGBM).
void RemoveDepthSpeckles(cv::Mat& points, cv::Mat& confidence, int max_area, double rel) {
  const int W = points.cols, H = points.rows;
  std::vector<char> seen(size_t(W) * H, 0);
  std::vector<int> stack, region;
  auto valid = [&](int q) { return confidence.at<float>(q / W, q % W) > 0; };
  for (int start = 0; start < W * H; ++start) {
    if (seen[start] || !valid(start)) continue;
    region.clear();
    stack.assign(1, start);
    seen[start] = 1;
    while (!stack.empty()) {
      const int q = stack.back();
      stack.pop_back();
      region.push_back(q);
      const int x = q % W, y = q / W;
      const float z = points.at<cv::Vec3f>(y, x)[2];
      const int nx[4] = {x - 1, x + 1, x, x}, ny[4] = {y, y, y - 1, y + 1};
      for (int k = 0; k < 4; ++k) {
        if (nx[k] < 0 || ny[k] < 0 || nx[k] >= W || ny[k] >= H) continue;
        const int r = ny[k] * W + nx[k];
        if (seen[r] || !valid(r) || std::abs(points.at<cv::Vec3f>(ny[k], nx[k])[2] - z) > rel * z) continue;
        seen[r] = 1;
        stack.push_back(r);
      }
    }
    if (int(region.size()) >= max_area) continue;
    for (int q : region) {
      confidence.at<float>(q / W, q % W) = 0.f;
      points.at<cv::Vec3f>(q / W, q % W) = cv::Vec3f::all(std::numeric_limits<float>::quiet_NaN());
    }
  }
}

}  // namespace dage
