#include "stages/core/classical/model_checks.h"

#include <cmath>
#include <cstdio>

namespace dage {
namespace {

std::string Percent(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.0f %%", 100 * x);
  return b;
}

}  // namespace

ModelCheck CheckModel(const SfmReconstruction& r, const MapperOptions& opt, const std::vector<std::string>& names) {
  ModelCheck out;
  const int n = int(r.images.size());
  const int reg = r.NumRegistered();
  auto fail = [&](const std::string& why) {
    out.ok = false;
    out.reason = why;
    return out;
  };
  if (n > 0 && double(reg) / n < opt.check_min_registered_share)
    return fail("only " + std::to_string(reg) + " of " + std::to_string(n) + " frames registered (" + Percent(double(reg) / n) + ", below " +
                Percent(opt.check_min_registered_share) + ")");
  // Per camera: the share of its observations in front of it, and its reprojection error.
  std::vector<int> front(n, 0), total(n, 0);
  double sq = 0;
  long obs = 0;
  for (const auto& tr : r.tracks) {
    if (!tr.triangulated) continue;
    for (const auto& o : tr.observations) {
      if (!r.images[o.frame].registered) continue;
      double z = 0;
      const Eigen::Vector2d px = ProjectPoint(r, o.frame, tr.X, &z);
      ++total[o.frame];
      if (z > 0 && std::isfinite(z)) {
        ++front[o.frame];
        sq += (px - r.keypoints[o.frame][o.keypoint]).squaredNorm();
        ++obs;
      }
    }
  }
  for (int i = 0; i < n; ++i) {
    if (!r.images[i].registered) continue;
    if (total[i] == 0) return fail("registered frame " + names[i] + " observes no 3D point");
    const double share = double(front[i]) / total[i];
    if (share < opt.check_min_front_share)
      return fail("frame " + names[i] + " has " + Percent(1 - share) + " of its points behind it (cheirality; a flipped camera)");
  }
  const double rmse = obs ? std::sqrt(sq / obs) : 0;
  if (!(rmse <= opt.check_max_rmse_px))
    return fail("reprojection RMSE " + std::to_string(rmse) + " px exceeds " + std::to_string(opt.check_max_rmse_px) +
                " px (wrong intrinsics, or the cameras disagree)");
  for (const auto& c : r.cameras)
    if (!(c.f > 0) || !std::isfinite(c.cx) || !std::isfinite(c.cy)) return fail("a camera has a non-positive or non-finite focal length");
  return out;
}

}  // namespace dage
