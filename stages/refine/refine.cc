#include "stages/refine/refine.h"

#include "scene/pointmap_lookup.h"

#include <omp.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "fusion/alignment.h"
#include "base/error.h"
#include "stages/core/classical/bundle_adjustment.h"
#include "stages/core/classical/features.h"
#include "stages/core/classical/incremental_mapper.h"
#include "stages/core/classical/matching.h"

namespace dage {
namespace {

bool ValidPoint(const cv::Vec3f& p) { return std::isfinite(p[2]) && p[2] > 0; }

// Fraction of sampled points of frame i that land inside frame j at an agreeing depth.
double Overlap(const FramePrediction& a, const FramePrediction& b, double rel) {
  if (a.points.empty() || b.points.empty()) return 0;
  int tried = 0, hit = 0;
  const int step = std::max(1, int(std::sqrt(double(a.points.rows) * a.points.cols / 400)));
  for (int y = step / 2; y < a.points.rows; y += step)
    for (int x = step / 2; x < a.points.cols; x += step) {
      const cv::Vec3f p = a.points.at<cv::Vec3f>(y, x);
      if (!ValidPoint(p) || !(a.confidence.at<float>(y, x) > 0)) continue;
      ++tried;
      PointmapSample sb;
      if (SamplePointmap(b, a.pose.CameraToWorld(Eigen::Vector3d(p[0], p[1], p[2])), &sb) && PointmapAgrees(sb, rel, false)) ++hit;
    }
  return tried ? double(hit) / tried : 0;
}

}  // namespace

RefineReport RefinePrediction(const std::vector<Frame>& frames, Prediction& pred, const RefineOptions& opt) {
  RefineReport rep;
  const int n = int(pred.frames.size());
  std::vector<int> reg;
  for (int i = 0; i < n; ++i)
    if (pred.frames[i].registered) reg.push_back(i);
  if (reg.size() < 2) Fail("", "refine needs at least 2 registered frames, got " + std::to_string(reg.size()), "check the core's output");
  if (int(frames.size()) != n) Fail("", "frame count differs between ingest and core", "re-run the core stage");
  const double s = pred.metric_scale;
  // Work in metric units at the original resolution.
  std::vector<Intrinsics> full(n);
  for (int i : reg) {
    const auto& f = pred.frames[i];
    full[i] = f.intrinsics.width == frames[i].width ? f.intrinsics : f.intrinsics.Rescaled(frames[i].width, frames[i].height);
  }
  // Overlap graph from the predicted geometry.
  std::vector<std::pair<int, int>> pairs;
  for (size_t a = 0; a < reg.size(); ++a)
    for (size_t b = a + 1; b < reg.size(); ++b) {
      const double o = std::max(Overlap(pred.frames[reg[a]], pred.frames[reg[b]], 0.05), Overlap(pred.frames[reg[b]], pred.frames[reg[a]], 0.05));
      if (o >= opt.overlap_min_fraction) pairs.emplace_back(int(a), int(b));
    }
  rep.pairs = int(pairs.size());
  std::vector<ImageFeatures> feats(reg.size());
  // Refinement wants precise tracks more than many: no adaptive detection (weaker keypoints) and
  // no guided matching (it adds matches that are less precisely localised; measured on the
  // noise-free synthetic refine case, the worst camera moved 0.8 -> 1.9 mm with it).
  FeatureOptions fo;
  fo.max_features = opt.max_features;
  fo.min_features_per_megapixel = 0;
#pragma omp parallel for schedule(dynamic, 1)
  for (int k = 0; k < int(reg.size()); ++k) feats[k] = ExtractFeatures(frames[reg[k]].image, fo);
  std::vector<Eigen::Matrix3d> K(reg.size());
  for (size_t k = 0; k < reg.size(); ++k) K[k] = full[reg[k]].K();
  MatchingOptions mo;
  mo.ratio = opt.ratio;
  mo.guided_max_inliers = 0;
  SfmReconstruction r;
  r.images.resize(reg.size());
  r.keypoints.resize(reg.size());
  const bool shared = !opt.per_frame_focal;
  for (size_t k = 0; k < reg.size(); ++k) {
    const auto& f = pred.frames[reg[k]];
    const Intrinsics& in = full[reg[k]];
    if (!shared || k == 0) r.cameras.push_back(SfmCamera::FromIntrinsics(in));  // the lens kept as the core gave it
    r.images[k].camera = shared ? 0 : int(k);
    r.images[k].registered = true;
    r.images[k].q = Eigen::Quaterniond(f.pose.RotationWorldToCamera());
    r.images[k].t = f.pose.TranslationWorldToCamera() * s;
    r.keypoints[k] = feats[k].keypoints;
  }
  r.UpdateUndistorted();
  std::vector<int> cam_of(reg.size());
  for (size_t k = 0; k < reg.size(); ++k) cam_of[k] = r.images[k].camera;
  const auto verified = MatchAndVerify(PinholeFeatures(feats, r.cameras, cam_of), pairs, K, true, mo);
  BuildTracks(r, verified);
  // Points initialised from the pointmaps: the median of the elements' back-projections.
  for (auto& tr : r.tracks) {
    std::vector<Eigen::Vector3d> X;
    for (const auto& e : tr.elements) {
      const auto& f = pred.frames[reg[e.frame]];
      const Eigen::Vector2d kp = r.keypoints[e.frame][e.keypoint];
      const double sx = double(f.points.cols) / frames[reg[e.frame]].width, sy = double(f.points.rows) / frames[reg[e.frame]].height;
      const int u = int(std::lround((kp.x() + 0.5) * sx - 0.5)), v = int(std::lround((kp.y() + 0.5) * sy - 0.5));
      if (f.points.empty() || u < 0 || v < 0 || u >= f.points.cols || v >= f.points.rows) continue;
      const cv::Vec3f p = f.points.at<cv::Vec3f>(v, u);
      if (!ValidPoint(p) || !(f.confidence.at<float>(v, u) > 0)) continue;
      // Depth along the keypoint's own ray: keeps the observation exact in its frame.
      const Eigen::Vector3d ray = full[reg[e.frame]].UnprojectWithLens(kp.x(), kp.y());
      const Eigen::Vector3d xc = ray * (p[2] * s);
      const Eigen::Vector3d xw = r.images[e.frame].q.conjugate() * (xc - r.images[e.frame].t);
      X.push_back(xw);
    }
    if (X.empty()) continue;
    Eigen::Vector3d med;
    for (int c = 0; c < 3; ++c) {
      std::vector<double> v;
      for (const auto& x : X) v.push_back(x(c));
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      med(c) = v[v.size() / 2];
    }
    tr.X = med;
    tr.triangulated = true;
    for (const auto& e : tr.elements) {
      double z;
      const Eigen::Vector2d err = ProjectPoint(r, e.frame, tr.X, &z) - r.keypoints[e.frame][e.keypoint];
      // Generous gate at init: pose noise can put a good observation tens of pixels off.
      if (z > 0 && err.norm() < 50.0) tr.observations.push_back(e);
    }
    if (tr.observations.size() < 2) { tr.triangulated = false; tr.observations.clear(); }
  }
  std::vector<Eigen::Vector3d> before;
  for (const auto& im : r.images) before.push_back(im.Centre());
  BundleOptions bo;
  bo.max_iterations = opt.max_iterations;
  bo.huber_px = opt.huber_px;
  bo.refine_focal = opt.refine_focal;
  bo.fixed_image = 0;
  // One thread: multi-threaded Ceres reduces the cost in a run-dependent order, so results differ
  // in the last bits from run to run, and a resumed run must reproduce an uninterrupted one.
  bo.num_threads = 1;
  BundleReport b1 = BundleAdjust(r, bo);
  rep.rmse_before_px = b1.initial_rmse_px;
  // Drop observations that stay far off, then adjust again.
  for (auto& tr : r.tracks) {
    if (!tr.triangulated) continue;
    std::vector<TrackElement> keep;
    for (const auto& o : tr.observations) {
      double z;
      if ((ProjectPoint(r, o.frame, tr.X, &z) - r.keypoints[o.frame][o.keypoint]).norm() <= opt.max_reproj_px && z > 0) keep.push_back(o);
    }
    tr.observations = keep;
    if (keep.size() < 2) { tr.triangulated = false; tr.observations.clear(); }
  }
  BundleReport b2 = BundleAdjust(r, bo);
  rep.rmse_after_px = b2.final_rmse_px;
  // Gauge: the refined configuration is mapped back onto the input poses by the similarity
  // that fits its camera centres best, so the prediction's frame and (metric) scale are kept;
  // with --free-scale the scale of that map is 1 and the adjusted scale is kept instead.
  std::vector<Eigen::Vector3d> after;
  for (const auto& im : r.images) after.push_back(im.Centre());
  Sim3 G;
  if (reg.size() >= 3) {
    G = Umeyama(after, before, !opt.free_scale);
  } else {
    G.s = opt.free_scale ? 1.0 : (before[1] - before[0]).norm() / std::max(1e-12, (after[1] - after[0]).norm());
    G.t = before[0] - G.s * after[0];
  }
  // Per-frame error and rejection of frames without support.
  std::vector<double> err(reg.size(), 0);
  std::vector<int> cnt(reg.size(), 0);
  for (const auto& tr : r.tracks) {
    if (!tr.triangulated) continue;
    for (const auto& o : tr.observations) {
      double z;
      err[o.frame] += (ProjectPoint(r, o.frame, tr.X, &z) - r.keypoints[o.frame][o.keypoint]).norm();
      cnt[o.frame]++;
      rep.observations++;
    }
    rep.tracks++;
  }
  rep.per_frame_error_px.assign(n, 0.0);
  for (size_t k = 0; k < reg.size(); ++k) {
    auto& f = pred.frames[reg[k]];
    rep.per_frame_error_px[reg[k]] = cnt[k] ? err[k] / cnt[k] : 0.0;
    if (cnt[k] < 10 && k != 0) {
      rep.rejected.push_back(f.name + ": only " + std::to_string(cnt[k]) + " track observations; pose kept as predicted");
      continue;
    }
    Pose p;
    p.R = G.R * r.images[k].q.conjugate().toRotationMatrix();
    p.t = G(after[k]) / s;
    f.pose = p;
    if (opt.refine_focal) {
      const SfmCamera& c = r.cameras[r.images[k].camera];
      const double ratio = c.f / (0.5 * (full[reg[k]].fx + full[reg[k]].fy));
      f.intrinsics.fx *= ratio;
      f.intrinsics.fy *= ratio;
    }
  }
  spdlog::info("refine: {} pairs, {} tracks, reprojection RMSE {:.3f} -> {:.3f} px", rep.pairs, rep.tracks, rep.rmse_before_px, rep.rmse_after_px);
  return rep;
}

}  // namespace dage
