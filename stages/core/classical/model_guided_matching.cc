#include "stages/core/classical/model_guided_matching.h"

#include <spdlog/spdlog.h>

#include <Eigen/Geometry>
#include <cmath>
#include <set>

namespace dage {
namespace {

Eigen::Matrix3d Skew(const Eigen::Vector3d& t) {
  Eigen::Matrix3d S;
  S << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  return S;
}

// Share of image i's model points that image j sees: in front, inside the frame, and with the
// two viewing rays within max_angle of each other (beyond it SIFT descriptors rarely match).
double CovisibleShare(const SfmReconstruction& r, int i, int j, const std::vector<std::vector<int>>& points_of, const cv::Size& size_j,
                      double max_angle_deg) {
  const auto& pts = points_of[i];
  if (pts.empty()) return 0;
  const Eigen::Vector3d ci = r.images[i].Centre(), cj = r.images[j].Centre();
  const double cos_max = std::cos(max_angle_deg * M_PI / 180);
  int seen = 0;
  for (int k : pts) {
    const Eigen::Vector3d& X = r.tracks[k].X;
    double z;
    const Eigen::Vector2d p = ProjectPoint(r, j, X, &z);
    if (!(z > 0) || p.x() < 0 || p.y() < 0 || p.x() >= size_j.width || p.y() >= size_j.height) continue;
    if ((X - ci).normalized().dot((X - cj).normalized()) < cos_max) continue;
    ++seen;
  }
  return double(seen) / pts.size();
}

}  // namespace

std::vector<VerifiedPair> ModelGuidedPairs(const std::vector<ImageFeatures>& feats, const std::vector<cv::Size>& sizes, const SfmReconstruction& r,
                                           const std::vector<VerifiedPair>& verified, const MatchingOptions& opt) {
  const int n = int(feats.size());
  std::set<std::pair<int, int>> have;
  for (const auto& v : verified) have.insert({std::min(v.i, v.j), std::max(v.i, v.j)});
  std::vector<std::vector<int>> points_of(n);
  for (size_t k = 0; k < r.tracks.size(); ++k) {
    if (!r.tracks[k].triangulated) continue;
    for (const auto& o : r.tracks[k].observations) points_of[o.frame].push_back(int(k));
  }
  std::vector<std::pair<int, int>> todo;
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      if (!r.images[i].registered || !r.images[j].registered || have.count({i, j})) continue;
      const double s = std::min(CovisibleShare(r, i, j, points_of, sizes[j], opt.model_guided_max_angle_deg),
                                CovisibleShare(r, j, i, points_of, sizes[i], opt.model_guided_max_angle_deg));
      if (s >= opt.model_guided_min_covisible) todo.push_back({i, j});
    }
  std::vector<VerifiedPair> out(todo.size());
#pragma omp parallel for schedule(dynamic, 1)
  for (long p = 0; p < long(todo.size()); ++p) {
    const auto [i, j] = todo[p];
    const Eigen::Matrix3d Ri = r.images[i].q.toRotationMatrix(), Rj = r.images[j].q.toRotationMatrix();
    const Eigen::Matrix3d R = Rj * Ri.transpose();
    const Eigen::Vector3d t = r.images[j].t - R * r.images[i].t;
    const Eigen::Matrix3d F = r.CameraOf(j).K().inverse().transpose() * Skew(t) * R * r.CameraOf(i).K().inverse();
    out[p].i = i;
    out[p].j = j;
    out[p].F = F;
    out[p].matches = GuidedMatches(feats[i], feats[j], F, opt.max_error_px, opt.ratio);
  }
  std::vector<VerifiedPair> kept;
  for (auto& v : out) {
    spdlog::debug("model-guided match {}-{}: {} matches", v.i, v.j, v.matches.size());
    if (int(v.matches.size()) >= opt.min_inliers) kept.push_back(std::move(v));
  }
  spdlog::info("classical: model-guided matching added {} of {} co-visible pairs", kept.size(), todo.size());
  return kept;
}

}  // namespace dage
