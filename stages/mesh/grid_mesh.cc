#include <cmath>

#include "stages/mesh/mesh.h"

namespace dage {

TriangleMesh GridMesh(const Prediction& pred, double max_rel_depth_jump) {
  TriangleMesh m;
  for (const auto& f : pred.frames) {
    if (!f.registered || f.points.empty()) continue;
    const int H = f.points.rows, W = f.points.cols;
    std::vector<int> idx(size_t(H) * W, -1);
    auto valid = [&](int x, int y) {
      const cv::Vec3f p = f.points.at<cv::Vec3f>(y, x);
      return f.confidence.at<float>(y, x) > 0 && std::isfinite(p[2]) && p[2] > 0;
    };
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        if (!valid(x, y)) continue;
        const cv::Vec3f p = f.points.at<cv::Vec3f>(y, x) * float(pred.metric_scale);
        const Eigen::Vector3d w = f.pose.R * Eigen::Vector3d(p[0], p[1], p[2]) + pred.metric_scale * f.pose.t;
        idx[size_t(y) * W + x] = int(m.vertices.size());
        m.vertices.push_back(w.cast<float>());
      }
    auto z = [&](int x, int y) { return f.points.at<cv::Vec3f>(y, x)[2]; };
    for (int y = 0; y + 1 < H; ++y)
      for (int x = 0; x + 1 < W; ++x) {
        const int a = idx[size_t(y) * W + x], b = idx[size_t(y) * W + x + 1], c = idx[size_t(y + 1) * W + x], d = idx[size_t(y + 1) * W + x + 1];
        if (a < 0 || b < 0 || c < 0 || d < 0) continue;
        const float zmin = std::min({z(x, y), z(x + 1, y), z(x, y + 1), z(x + 1, y + 1)});
        const float zmax = std::max({z(x, y), z(x + 1, y), z(x, y + 1), z(x + 1, y + 1)});
        if (zmax - zmin > max_rel_depth_jump * zmin) continue;  // do not bridge depth discontinuities
        m.faces.push_back({a, c, b});
        m.faces.push_back({b, c, d});
      }
  }
  return m;
}

}  // namespace dage
