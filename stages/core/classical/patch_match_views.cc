// PatchMatch's view selection: which frames serve as sources of a reference frame.
#include <algorithm>
#include <cmath>

#include "stages/core/classical/patch_match.h"

namespace dage {

std::vector<int> SelectSourceFrames(const Prediction& pred, int ref, int k, double min_angle_deg) {
  const int n = int(pred.frames.size());
  std::vector<double> score(n, 0.0);
  const Eigen::Vector3d cr = pred.frames[ref].pose.Centre();
  bool any = false;
  for (const auto& sp : pred.sparse.points) {
    bool sees = false;
    for (const auto& te : sp.track) sees |= te.frame == ref;
    if (!sees) continue;
    const Eigen::Vector3d a = (sp.xyz - cr).normalized();
    for (const auto& te : sp.track) {
      if (te.frame == ref || !pred.frames[te.frame].registered) continue;
      const Eigen::Vector3d b = (sp.xyz - pred.frames[te.frame].pose.Centre()).normalized();
      const double ang = std::acos(std::clamp(a.dot(b), -1.0, 1.0)) * 180.0 / M_PI;
      // Prefer 5-40 degree baselines: small angles give poor depth, large ones poor matching.
      const double w = ang < min_angle_deg ? 0.0 : ang < 5 ? ang / 5 : ang < 40 ? 1.0 : std::max(0.0, 1.0 - (ang - 40) / 30);
      score[te.frame] += w;
      any = true;
    }
  }
  if (!any) {
    for (int j = 0; j < n; ++j) {
      if (j == ref || !pred.frames[j].registered) continue;
      const double dist = (pred.frames[j].pose.Centre() - cr).norm();
      const double dirdot = pred.frames[j].pose.R.col(2).dot(pred.frames[ref].pose.R.col(2));
      score[j] = dirdot > 0.3 ? dirdot / (1e-6 + dist) : 0.0;
    }
  }
  std::vector<std::pair<double, int>> order;
  for (int j = 0; j < n; ++j)
    if (j != ref && score[j] > 0) order.emplace_back(-score[j], j);
  std::sort(order.begin(), order.end());
  std::vector<int> out;
  for (int q = 0; q < std::min<int>(k, order.size()); ++q) out.push_back(order[q].second);
  return out;
}

}  // namespace dage
