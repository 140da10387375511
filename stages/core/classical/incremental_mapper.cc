#include "stages/core/classical/incremental_mapper.h"

#include <omp.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <map>
#include <numeric>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "base/progress.h"
#include "base/error.h"
#include "stages/core/classical/bundle_adjustment.h"

namespace dage {
namespace {

struct UnionFind {
  std::vector<int> parent;
  explicit UnionFind(int n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  int Find(int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  }
  void Union(int a, int b) {
    a = Find(a); b = Find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
};

}  // namespace

void BuildTracks(SfmReconstruction& r, const std::vector<VerifiedPair>& pairs) {
  const int n = int(r.images.size());
  std::vector<int> offset(n + 1, 0);
  for (int i = 0; i < n; ++i) offset[i + 1] = offset[i] + int(r.keypoints[i].size());
  UnionFind uf(offset[n]);
  std::vector<char> matched(offset[n], 0);
  for (const auto& p : pairs)
    for (auto [a, b] : p.matches) {
      uf.Union(offset[p.i] + a, offset[p.j] + b);
      matched[offset[p.i] + a] = matched[offset[p.j] + b] = 1;
    }
  std::map<int, int> root_to_track;
  std::vector<std::vector<TrackElement>> elems;
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < int(r.keypoints[i].size()); ++k) {
      const int node = offset[i] + k;
      if (!matched[node]) continue;
      const int root = uf.Find(node);
      auto it = root_to_track.find(root);
      if (it == root_to_track.end()) {
        it = root_to_track.emplace(root, int(elems.size())).first;
        elems.emplace_back();
      }
      elems[it->second].push_back({i, k});
    }
  for (auto& im : r.images) im.kp_track.assign(r.keypoints[&im - &r.images[0]].size(), -1);
  for (auto& e : elems) {
    // A track that holds two keypoints of one image is ambiguous there: drop those images.
    std::map<int, int> count;
    for (const auto& t : e) count[t.frame]++;
    std::vector<TrackElement> clean;
    for (const auto& t : e)
      if (count[t.frame] == 1) clean.push_back(t);
    if (clean.size() < 2) continue;
    const int id = int(r.tracks.size());
    SfmTrack tr;
    tr.elements = clean;
    for (const auto& t : clean) r.images[t.frame].kp_track[t.keypoint] = id;
    r.tracks.push_back(std::move(tr));
  }
}

namespace {

double ReprojError(const SfmReconstruction& r, const TrackElement& o, const Eigen::Vector3d& X, double* z) {
  return (ProjectPoint(r, o.frame, X, z) - r.keypoints[o.frame][o.keypoint]).norm();
}

// Tries to (re)triangulate a track from its registered elements; keeps the observations that
// reproject within the threshold in front of the camera.
bool TriangulateTrack(SfmReconstruction& r, SfmTrack& tr, const MapperOptions& opt) {
  std::vector<TrackElement> obs;
  for (const auto& e : tr.elements)
    if (r.images[e.frame].registered) obs.push_back(e);
  if (obs.size() < 2) return false;
  for (int round = 0; round < 2; ++round) {
    Eigen::Vector3d X;
    if (!TriangulateDlt(r, obs, &X)) return false;
    std::vector<TrackElement> good;
    for (const auto& o : obs) {
      double z;
      if (ReprojError(r, o, X, &z) <= opt.max_reproj_px && z > 0) good.push_back(o);
    }
    if (good.size() == obs.size() || good.size() < 2) {
      if (good.size() < 2) {
        if (round == 0 && obs.size() > 2) {
          // Outliers can drag the linear solution: fall back to the best-agreeing pair.
          double best = 1e30;
          std::vector<TrackElement> bp;
          for (size_t a = 0; a < obs.size(); ++a)
            for (size_t b = a + 1; b < obs.size(); ++b) {
              Eigen::Vector3d Y;
              if (!TriangulateDlt(r, {obs[a], obs[b]}, &Y)) continue;
              double za, zb;
              const double e = ReprojError(r, obs[a], Y, &za) + ReprojError(r, obs[b], Y, &zb);
              if (za > 0 && zb > 0 && e < best) { best = e; bp = {obs[a], obs[b]}; }
            }
          if (bp.empty()) return false;
          obs = bp;
          continue;
        }
        return false;
      }
      if (MaxTriangulationAngleDeg(r, good, X) < opt.min_tri_angle_deg) return false;
      tr.X = X;
      tr.observations = good;
      tr.triangulated = true;
      return true;
    }
    obs = good;
  }
  return false;
}

int FilterObservations(SfmReconstruction& r, const MapperOptions& opt) {
  int removed = 0;
  for (auto& tr : r.tracks) {
    if (!tr.triangulated) continue;
    std::vector<TrackElement> keep;
    for (const auto& o : tr.observations) {
      double z;
      if (ReprojError(r, o, tr.X, &z) <= opt.max_reproj_px && z > 0) keep.push_back(o);
      else ++removed;
    }
    tr.observations = keep;
    if (int(keep.size()) < std::max(2, opt.min_track_length) || MaxTriangulationAngleDeg(r, keep, tr.X) < opt.min_tri_angle_deg) {
      tr.triangulated = false;
      tr.observations.clear();
    }
  }
  return removed;
}

int Retriangulate(SfmReconstruction& r, const MapperOptions& opt) {
  int added = 0;
  for (auto& tr : r.tracks) {
    if (tr.triangulated) {
      // Extend existing points with newly registered observations that agree.
      for (const auto& e : tr.elements) {
        if (!r.images[e.frame].registered) continue;
        bool have = false;
        for (const auto& o : tr.observations) have |= (o.frame == e.frame);
        if (have) continue;
        double z;
        if (ReprojError(r, e, tr.X, &z) <= opt.max_reproj_px && z > 0) tr.observations.push_back(e);
      }
      continue;
    }
    added += TriangulateTrack(r, tr, opt);
  }
  return added;
}

BundleOptions MakeBundleOptions(const MapperOptions& opt, int iterations) {
  BundleOptions b;
  b.max_iterations = iterations;
  b.function_tolerance = opt.ba_function_tolerance;
  b.huber_px = opt.huber_px;
  b.refine_focal = opt.refine_focal;
  // One thread: multi-threaded Ceres reduces the cost in a run-dependent order, so results differ
  // in the last bits from run to run, and a resumed run must reproduce an uninterrupted one.
  b.num_threads = 1;
  return b;
}

// Two-view geometry of a candidate initial pair: relative pose from the five-point solver on
// the current intrinsics, and the median triangulation angle of its inliers.
struct InitCandidate {
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  double median_angle_deg = 0;
  int inliers = 0;
  double homography_ratio = 0;  // homography inliers / essential-matrix inliers
  bool degenerate_homography = false;  // no two-view model, and a homography explains most matches
};

bool TwoView(const SfmReconstruction& r, const VerifiedPair& p, InitCandidate* out) {
  const SfmCamera& ci = r.CameraOf(p.i);
  const SfmCamera& cj = r.CameraOf(p.j);
  std::vector<cv::Point2d> a, b;
  for (auto [x, y] : p.matches) {
    const auto& ka = r.undistorted[p.i][x];
    const auto& kb = r.undistorted[p.j][y];
    a.emplace_back((ka.x() - ci.cx) / ci.f, (ka.y() - ci.cy) / ci.f);
    b.emplace_back((kb.x() - cj.cx) / cj.f, (kb.y() - cj.cy) / cj.f);
  }
  if (a.size() < 8) return false;
  cv::Mat mask;
  const double thr = 2.0 / std::sqrt(ci.f * cj.f);
  // A pair that one homography explains (pure rotation, identical frames, a single plane) fixes
  // no depth: COLMAP's initial-pair rule rejects it the same way. Measured before the essential
  // matrix, which such a pair leaves degenerate.
  cv::Mat hmask;
  cv::Mat H = cv::findHomography(a, b, cv::RANSAC, thr * 2, hmask, 2000, 0.999);
  const int h_inliers = H.empty() ? 0 : cv::countNonZero(hmask);
  out->homography_ratio = double(h_inliers) / a.size();
  cv::Mat E = cv::findEssentialMat(a, b, cv::Mat::eye(3, 3, CV_64F), cv::RANSAC, 0.9999, thr, mask);
  out->degenerate_homography = out->homography_ratio > 0.5;  // if no two-view model follows, this is why
  if (E.rows != 3 || E.cols != 3) return false;
  const int e_inliers = cv::countNonZero(mask);
  out->homography_ratio = double(h_inliers) / std::max(1, e_inliers);
  cv::Mat R, t;
  const int good = cv::recoverPose(E, a, b, cv::Mat::eye(3, 3, CV_64F), R, t, mask);
  if (good < 30) return false;
  cv::cv2eigen(R, out->R);
  cv::cv2eigen(t, out->t);
  out->inliers = good;
  std::vector<double> angles;
  const Eigen::Vector3d cj_centre = -out->R.transpose() * out->t;
  for (size_t k = 0; k < a.size(); ++k) {
    if (!mask.at<uchar>(int(k))) continue;
    const Eigen::Vector3d ra(a[k].x, a[k].y, 1), rb = out->R.transpose() * Eigen::Vector3d(b[k].x, b[k].y, 1);
    // Midpoint-free angle: the angle between the two rays in the first camera frame.
    const double c = std::clamp(ra.normalized().dot(rb.normalized()), -1.0, 1.0);
    angles.push_back(std::acos(c) * 180.0 / M_PI);
  }
  (void)cj_centre;
  if (angles.empty()) return false;
  std::nth_element(angles.begin(), angles.begin() + angles.size() / 2, angles.end());
  out->median_angle_deg = angles[angles.size() / 2];
  return true;
}

// Registers image i from a verified pair with a registered image j when too few 2D-3D
// correspondences exist for PnP: rotation and baseline direction from the five-point solver,
// the baseline length from the few 3D points i does see (median of per-point scales).
bool RegisterFromPair(SfmReconstruction& r, int i, const std::vector<VerifiedPair>& pairs, const MapperOptions& opt) {
  struct Try { int j; const VerifiedPair* p; };
  std::vector<Try> tries;
  for (const auto& p : pairs) {
    const int other = p.i == i ? p.j : (p.j == i ? p.i : -1);
    if (other >= 0 && r.images[other].registered && int(p.matches.size()) >= 2 * opt.min_pnp_inliers) tries.push_back({other, &p});
  }
  std::sort(tries.begin(), tries.end(), [](const Try& a, const Try& b) { return a.p->matches.size() > b.p->matches.size(); });
  for (const auto& tr : tries) {
    const int j = tr.j;
    const SfmCamera& ci = r.CameraOf(i);
    const SfmCamera& cj = r.CameraOf(j);
    std::vector<cv::Point2d> a, b;  // a: in j, b: in i
    for (auto [x, y] : tr.p->matches) {
      const int kj = tr.p->i == j ? x : y, ki = tr.p->i == j ? y : x;
      const auto& pj = r.undistorted[j][kj];
      const auto& pi = r.undistorted[i][ki];
      a.emplace_back((pj.x() - cj.cx) / cj.f, (pj.y() - cj.cy) / cj.f);
      b.emplace_back((pi.x() - ci.cx) / ci.f, (pi.y() - ci.cy) / ci.f);
    }
    cv::Mat mask;
    const double thr = 2.0 / std::sqrt(ci.f * cj.f);
    cv::Mat E = cv::findEssentialMat(a, b, cv::Mat::eye(3, 3, CV_64F), cv::RANSAC, 0.9999, thr, mask);
    if (E.rows != 3 || E.cols != 3) continue;
    cv::Mat Rm, tm;
    if (cv::recoverPose(E, a, b, cv::Mat::eye(3, 3, CV_64F), Rm, tm, mask) < 2 * opt.min_pnp_inliers) continue;
    Eigen::Matrix3d Rrel;
    Eigen::Vector3d trel;
    cv::cv2eigen(Rm, Rrel);
    cv::cv2eigen(tm, trel);
    // x_i ~ Rrel X_j + s trel for every 3D point i observes.
    const Eigen::Matrix3d Rj = r.images[j].q.toRotationMatrix();
    std::vector<double> scales;
    std::vector<std::pair<Eigen::Vector3d, Eigen::Vector2d>> corr;
    for (int k = 0; k < int(r.images[i].kp_track.size()); ++k) {
      const int tk = r.images[i].kp_track[k];
      if (tk < 0 || !r.tracks[tk].triangulated) continue;
      const Eigen::Vector3d Xj = Rj * r.tracks[tk].X + r.images[j].t;
      const Eigen::Vector2d& kp = r.undistorted[i][k];
      const Eigen::Vector3d x((kp.x() - ci.cx) / ci.f, (kp.y() - ci.cy) / ci.f, 1.0);
      const Eigen::Vector3d xt = x.cross(trel), xr = x.cross(Rrel * Xj);
      if (xt.squaredNorm() < 1e-12) continue;
      const double sc = -xr.dot(xt) / xt.squaredNorm();
      if (sc > 0) scales.push_back(sc);
      corr.push_back({r.tracks[tk].X, kp});
    }
    if (scales.size() < 3) continue;
    std::nth_element(scales.begin(), scales.begin() + scales.size() / 2, scales.end());
    const double s = scales[scales.size() / 2];
    const Eigen::Matrix3d Ri = Rrel * Rj;
    const Eigen::Vector3d ti = Rrel * r.images[j].t + s * trel;
    int agree = 0;
    for (const auto& [X, kp] : corr) {
      const Eigen::Vector3d xc = Ri * X + ti;
      if (xc.z() <= 0) continue;
      agree += (Eigen::Vector2d(ci.f * xc.x() / xc.z() + ci.cx, ci.f * xc.y() / xc.z() + ci.cy) - kp).norm() <= opt.pnp_error_px;
    }
    if (agree < 3 || agree * 2 < int(corr.size())) continue;
    r.images[i].q = Eigen::Quaterniond(Ri);
    r.images[i].t = ti;
    r.images[i].registered = true;
    return true;
  }
  return false;
}

// Cameras, one unregistered image per feature set and its keypoints, and the tracks of the
// verified pairs: where both the incremental mapper and the known-pose triangulation start.
SfmReconstruction StartReconstruction(const std::vector<ImageFeatures>& feats, const std::vector<VerifiedPair>& pairs,
                                      const std::vector<SfmCamera>& cameras, const std::vector<int>& camera_of_image) {
  SfmReconstruction r;
  r.cameras = cameras;
  r.images.resize(feats.size());
  r.keypoints.resize(feats.size());
  for (size_t i = 0; i < feats.size(); ++i) {
    r.images[i].camera = camera_of_image[i];
    r.keypoints[i] = feats[i].keypoints;
  }
  r.UpdateUndistorted();
  BuildTracks(r, pairs);
  spdlog::info("mapper: {} tracks from {} verified pairs", r.tracks.size(), pairs.size());
  if (pairs.empty()) Fail("", "no image pair could be matched (textureless, blurred or unrelated images?)", "give overlapping, textured photos");
  return r;
}

}  // namespace

IncrementalMapper::IncrementalMapper(const std::vector<ImageFeatures>& feats, const std::vector<VerifiedPair>& pairs,
                                     const std::vector<SfmCamera>& cameras, const std::vector<int>& camera_of_image,
                                     const MapperOptions& opt, const std::vector<std::string>& names)
    : r_(StartReconstruction(feats, pairs, cameras, camera_of_image)), pairs_(pairs), opt_(opt), names_(names), n_(int(feats.size())),
      failures_(feats.size(), 0), retries_left_(2 * int(feats.size())) {
  bundle_ = MakeBundleOptions(opt_, opt_.ba_max_iterations);
}

void IncrementalMapper::InitializeFromBestPair(const std::vector<char>& covered) {
  // Initial pair: among pairs with enough parallax, the one whose images are best connected
  // (most verified matches overall) and which has the most inliers itself.
  std::vector<int> connectivity(n_, 0);
  for (const auto& p : pairs_) {
    connectivity[p.i] += int(p.matches.size());
    connectivity[p.j] += int(p.matches.size());
  }
  std::vector<int> order(pairs_.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    const double sa = double(pairs_[a].matches.size()) * std::sqrt(double(connectivity[pairs_[a].i]) * connectivity[pairs_[a].j]);
    const double sb = double(pairs_[b].matches.size()) * std::sqrt(double(connectivity[pairs_[b].i]) * connectivity[pairs_[b].j]);
    return sa > sb;
  });
  int init = -1;
  InitCandidate best;
  double best_angle_seen = 0;
  // Why candidates failed, so the error names the real cause.
  int no_two_view = 0, homography = 0, low_parallax = 0;
  size_t most_matches = 0;
  for (const auto& p : pairs_) most_matches = std::max(most_matches, p.matches.size());
  // First the best-connected pairs; when none of those has parallax (a dense capture, where
  // the best-connected pairs are neighbours a few centimetres apart), the pairs with the most
  // matches that no homography explains: the wide ones.
  std::vector<char> tried_pair(pairs_.size(), 0);
  auto try_pairs = [&](const std::vector<int>& ranked, int budget) {
    for (int k = 0, tried = 0; k < int(ranked.size()) && tried < budget; ++k) {
      const int idx = ranked[k];
      const auto& cand = pairs_[idx];
      if (tried_pair[idx]) continue;
      if (!covered.empty() && covered[cand.i] && covered[cand.j]) continue;  // inside an earlier model
      tried_pair[idx] = 1;
      ++tried;
      InitCandidate c;
      if (!TwoView(r_, cand, &c)) {
        ++(c.degenerate_homography ? homography : no_two_view);
        continue;
      }
      if (c.homography_ratio > opt_.init_max_homography_ratio) { ++homography; continue; }
      best_angle_seen = std::max(best_angle_seen, c.median_angle_deg);
      if (c.median_angle_deg >= opt_.init_min_angle_deg) {
        init = idx;
        best = c;
        return;
      }
      ++low_parallax;
    }
  };
  try_pairs(order, opt_.init_candidates);
  if (init < 0 && opt_.init_wide_candidates > 0) {
    auto unexplained = [&](int k) { return std::max(0, int(pairs_[k].matches.size()) - pairs_[k].homography_inliers); };
    std::vector<int> wide = order;
    std::stable_sort(wide.begin(), wide.end(), [&](int a, int b) { return unexplained(a) > unexplained(b); });
    try_pairs(wide, opt_.init_wide_candidates);
    if (init >= 0) spdlog::debug("mapper: initial pair found among the wide pairs ({} matches no homography explains)", unexplained(init));
  }
  if (init < 0) {
    const std::string pairs_text = std::to_string(pairs_.size()) + " verified pair" + (pairs_.size() == 1 ? "" : "s");
    if (pairs_.empty())
      Fail("", "no image pair passed geometric verification, so there is no initial model",
           "give overlapping, textured views (lower --Features.min_contrast_threshold, give --intrinsics, or add views between these)");
    if (low_parallax == 0 && homography == 0)
      Fail("", pairs_text + ", none with enough inliers for a two-view model (most: " + std::to_string(most_matches) + " matches)",
           "give overlapping, textured views (or --intrinsics, which verification then uses)");
    if (low_parallax == 0)
      Fail("", "no image pair has parallax: each of the " + pairs_text + " is explained by a homography (rotation in place, identical frames, or a single plane)",
           "move the camera between shots");
    Fail("", "no image pair has enough parallax for an initial model (largest median angle " + std::to_string(best_angle_seen) +
             " deg; pure rotation or identical frames?)", "move the camera between shots");
  }
  const auto& p = pairs_[init];
  r_.images[p.i].registered = r_.images[p.j].registered = true;
  r_.images[p.i].q = Eigen::Quaterniond::Identity();
  r_.images[p.i].t.setZero();
  r_.images[p.j].q = Eigen::Quaterniond(best.R);
  r_.images[p.j].t = best.t;
  spdlog::info("mapper: initial pair {} - {} ({} inliers, median angle {:.1f} deg)", names_[p.i], names_[p.j], best.inliers, best.median_angle_deg);
  Retriangulate(r_, opt_);
  bundle_.fixed_image = p.i;
  BundleAdjust(r_, Bundle());
  FilterObservations(r_, opt_);
}

void IncrementalMapper::InitializeFromModel(const SfmReconstruction& model) {
  r_.cameras = model.cameras;
  bool lens = false;
  for (const auto& c : r_.cameras) lens |= c.HasLens();
  // A lens the model dropped stays dropped; one it kept is refined on.
  lens_held_ = !lens;
  bundle_.fixed_image = -1;
  for (int i = 0; i < n_; ++i) {
    r_.images[i].q = model.images[i].q;
    r_.images[i].t = model.images[i].t;
    r_.images[i].registered = model.images[i].registered;
    if (r_.images[i].registered && bundle_.fixed_image < 0) bundle_.fixed_image = i;
  }
  r_.UpdateUndistorted();
  Retriangulate(r_, opt_);
  BundleAdjust(r_, Bundle());
  FilterObservations(r_, opt_);
  Retriangulate(r_, opt_);
}

std::vector<int> IncrementalMapper::NextImages() const {
  // Next best images: the most 2D-3D correspondences first.
  std::vector<std::pair<int, int>> cand;
  for (int i = 0; i < n_; ++i) {
    if (r_.images[i].registered || failures_[i] >= 2) continue;
    int c = 0;
    for (int tk : r_.images[i].kp_track)
      if (tk >= 0 && r_.tracks[tk].triangulated) ++c;
    if (c >= opt_.min_pnp_inliers) cand.emplace_back(-c, i);
  }
  std::sort(cand.begin(), cand.end());
  std::vector<int> out;
  for (const auto& c : cand) out.push_back(c.second);
  return out;
}

bool IncrementalMapper::RegisterImage(int i) {
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  std::vector<int> kps;
  for (int k = 0; k < int(r_.images[i].kp_track.size()); ++k) {
    const int tk = r_.images[i].kp_track[k];
    if (tk < 0 || !r_.tracks[tk].triangulated) continue;
    const auto& X = r_.tracks[tk].X;
    obj.emplace_back(X.x(), X.y(), X.z());
    img.emplace_back(r_.undistorted[i][k].x(), r_.undistorted[i][k].y());
    kps.push_back(k);
  }
  const SfmCamera& cam = r_.CameraOf(i);
  cv::Mat K = (cv::Mat_<double>(3, 3) << cam.f, 0, cam.cx, 0, cam.f, cam.cy, 0, 0, 1);
  cv::Mat rvec, tvec, inl;
  bool ok = false;
  try {
    ok = cv::solvePnPRansac(obj, img, K, cv::noArray(), rvec, tvec, false, 2000, opt_.pnp_error_px, 0.9999, inl, cv::SOLVEPNP_EPNP);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok || inl.rows < opt_.min_pnp_inliers) {
    failures_[i]++;
    return false;
  }
  std::vector<cv::Point3d> obj_in;
  std::vector<cv::Point2d> img_in;
  for (int k = 0; k < inl.rows; ++k) {
    obj_in.push_back(obj[inl.at<int>(k)]);
    img_in.push_back(img[inl.at<int>(k)]);
  }
  cv::solvePnP(obj_in, img_in, K, cv::noArray(), rvec, tvec, true, cv::SOLVEPNP_ITERATIVE);
  cv::Mat Rm;
  cv::Rodrigues(rvec, Rm);
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  cv::cv2eigen(Rm, R);
  cv::cv2eigen(tvec, t);
  r_.images[i].q = Eigen::Quaterniond(R);
  r_.images[i].t = t;
  r_.images[i].registered = true;
  spdlog::info("mapper: registered {} ({} of {} correspondences)", names_[i], inl.rows, obj.size());
  // Attach inlier observations to their points.
  for (int k = 0; k < inl.rows; ++k) {
    const int kp = kps[inl.at<int>(k)];
    r_.tracks[r_.images[i].kp_track[kp]].observations.push_back({i, kp});
  }
  return true;
}

bool IncrementalMapper::RescueFromRelativePose() {
  // Last resort before giving up: register from a strong pair with a registered image.
  bool rescued = false;
  for (int i = 0; i < n_ && !rescued; ++i) {
    if (r_.images[i].registered || failures_[i] >= 3) continue;
    if (RegisterFromPair(r_, i, pairs_, opt_)) {
      spdlog::info("mapper: registered {} from a two-view relative pose", names_[i]);
      rescued = true;
    } else {
      failures_[i] = 3;
    }
  }
  if (!rescued) return false;
  Retriangulate(r_, opt_);
  BundleAdjust(r_, Bundle());
  FilterObservations(r_, opt_);
  Retriangulate(r_, opt_);
  // A rescued image must end up supported by enough points, else it is taken out again.
  std::vector<int> support(n_, 0);
  for (const auto& tr : r_.tracks)
    if (tr.triangulated)
      for (const auto& o : tr.observations) support[o.frame]++;
  for (int i = 0; i < n_; ++i) {
    if (!r_.images[i].registered || support[i] >= opt_.min_pnp_inliers) continue;
    spdlog::info("mapper: {} has only {} supporting points; unregistered", names_[i], support[i]);
    r_.images[i].registered = false;
    for (auto& tr : r_.tracks) {
      auto& ob = tr.observations;
      ob.erase(std::remove_if(ob.begin(), ob.end(), [&](const TrackElement& e) { return e.frame == i; }), ob.end());
      if (tr.triangulated && ob.size() < 2) { tr.triangulated = false; ob.clear(); }
    }
    failures_[i] = 3;
  }
  return true;
}

void IncrementalMapper::TriangulateAndAdjust() {
  Retriangulate(r_, opt_);
  ++since_global_;
  // Global BA after every registration while the model is small, then every few images.
  const int reg = r_.NumRegistered();
  if (reg <= 20 || since_global_ >= std::max(1, reg / 10)) {
    bundle_.max_iterations = reg <= 20 ? opt_.ba_max_iterations : 25;
    BundleAdjust(r_, Bundle());
    since_global_ = 0;
    // The model grew and moved: images that failed before (too few or inconsistent 2D-3D
    // correspondences, a loop not yet closed) are tried again, as COLMAP does. Bounded, since
    // an image taken out again could otherwise come back forever.
    if (retries_left_ > 0) {
      --retries_left_;
      for (int i = 0; i < n_; ++i)
        if (!r_.images[i].registered) failures_[i] = 0;
    }
  }
  FilterObservations(r_, opt_);
  Retriangulate(r_, opt_);
}

BundleReport IncrementalMapper::FinalAdjust() {
  // Final global adjustment (principal point too when asked), filtering, re-triangulation.
  for (int round = 0; round < 2; ++round) {
    bundle_.max_iterations = opt_.ba_max_iterations * 2;
    bundle_.refine_principal_point = opt_.refine_principal_point && opt_.refine_focal && round == 1 &&
                                     r_.NumRegistered() >= opt_.principal_point_min_images;
    const SfmReconstruction saved = bundle_.refine_principal_point ? r_ : SfmReconstruction();
    bundle_.principal_point_prior_px = 0;
    if (bundle_.refine_principal_point && !r_.cameras.empty())
      bundle_.principal_point_prior_px = opt_.principal_point_prior * 2.0 * std::max(r_.cameras[0].cx, r_.cameras[0].cy);
    const BundleReport pp_rep = BundleAdjust(r_, Bundle());
    if (bundle_.refine_principal_point) {
      spdlog::debug("mapper: principal point refinement: RMSE {:.4f} -> {:.4f} px, ({:.1f}, {:.1f}) -> ({:.1f}, {:.1f})", pp_rep.initial_rmse_px,
                    pp_rep.final_rmse_px, saved.cameras[0].cx, saved.cameras[0].cy, r_.cameras[0].cx, r_.cameras[0].cy);
      // The principal point is weakly observable: keep it only when it stays plausible.
      bool plausible = true;
      for (size_t c = 0; c < r_.cameras.size(); ++c) {
        const double dx = std::abs(r_.cameras[c].cx - saved.cameras[c].cx), dy = std::abs(r_.cameras[c].cy - saved.cameras[c].cy);
        const double side = 2.0 * std::max(saved.cameras[c].cx, saved.cameras[c].cy);
        plausible &= dx < opt_.principal_point_max_shift * side && dy < opt_.principal_point_max_shift * side;
      }
      if (!plausible) {
        spdlog::info("mapper: refined principal point implausible; kept at the image centre");
        r_ = saved;
        bundle_.refine_principal_point = false;
        BundleAdjust(r_, Bundle());
      }
    }
    FilterObservations(r_, opt_);
    Retriangulate(r_, opt_);
  }
  DropUnsupportedLens();
  BundleReport final_rep = BundleAdjust(r_, Bundle());
  FilterObservations(r_, opt_);
  return final_rep;
}

void IncrementalMapper::DropUnsupportedLens() {
  bool any = false;
  for (const auto& c : r_.cameras) any |= c.HasLens();
  if (!any || lens_held_) return;
  // The lens is kept only when the observations ask for it: the same model adjusted without it
  // must fit clearly worse. Where the views do not pin the distortion down (a small object in
  // the middle of the frames), k1 trades against the focal and the structure at no gain in
  // reprojection error (templeSparseRing: k1 -0.53, focal +4 %, RMSE equal to 1e-4).
  SfmReconstruction lensless = r_;
  for (auto& c : lensless.cameras) c.lens = {0, 0, 0, 0};
  lensless.UpdateUndistorted();
  BundleOptions held = Bundle();
  held.refine_lens = false;
  const BundleReport without = BundleAdjust(lensless, held);
  const BundleReport with = BundleAdjust(r_, Bundle());
  const bool keep = with.final_rmse_px < (1.0 - opt_.lens_min_rmse_gain) * without.final_rmse_px;
  spdlog::info("mapper: lens {}: reprojection RMSE {:.4f} px with it, {:.4f} px without", keep ? "kept" : "dropped (not supported by the views)",
               with.final_rmse_px, without.final_rmse_px);
  if (!keep) {
    r_ = std::move(lensless);
    lens_held_ = true;
  }
}

BundleOptions IncrementalMapper::Bundle() const {
  // The lens stays at its start until enough views constrain it: on two or three views the
  // distortion trades against the structure (COLMAP holds it the same way).
  BundleOptions b = bundle_;
  b.refine_lens = opt_.refine_lens && !lens_held_ && r_.NumRegistered() >= opt_.lens_min_images;
  return b;
}

void IncrementalMapper::LogUnregistered() const {
  for (int i = 0; i < n_; ++i) {
    if (r_.images[i].registered) continue;
    int c = 0;
    for (int tk : r_.images[i].kp_track) c += tk >= 0 && r_.tracks[tk].triangulated;
    spdlog::debug("mapper: {} left with {} 2D-3D correspondences ({} failures)", names_[i], c, failures_[i]);
  }
}

MapperReport IncrementalMapper::Report(const BundleReport& final_bundle) const {
  MapperReport rep;
  rep.registered = r_.NumRegistered();
  for (int i = 0; i < n_; ++i)
    if (!r_.images[i].registered) rep.unregistered.push_back(i);
  rep.final_rmse_px = final_bundle.final_rmse_px;
  int pts = 0;
  size_t obs = 0;
  for (const auto& tr : r_.tracks)
    if (tr.triangulated) { ++pts; obs += tr.observations.size(); }
  rep.points = pts;
  rep.mean_track_length = pts ? double(obs) / pts : 0;
  return rep;
}

namespace {

// Registers images one by one (the next best by PnP, else a relative-pose rescue) until none
// is left that can be, then the final adjustment.
void GrowUntilDone(IncrementalMapper& mapper, int images, MapperReport* report) {
  Progress prog("sfm", images);
  prog.Tick(mapper.Reconstruction().NumRegistered());
  while (true) {
    Progress::ThrowIfInterrupted("structure from motion");
    const std::vector<int> next = mapper.NextImages();
    if (next.empty()) {
      if (mapper.RescueFromRelativePose()) {
        prog.Tick();
        continue;
      }
      mapper.LogUnregistered();
      break;
    }
    bool registered_one = false;
    for (int i : next)
      if (mapper.RegisterImage(i)) {
        registered_one = true;
        prog.Tick();
        break;
      }
    if (!registered_one) continue;  // failures counted; try the remaining candidates
    mapper.TriangulateAndAdjust();
  }
  prog.Done();
  const BundleReport final_rep = mapper.FinalAdjust();
  *report = mapper.Report(final_rep);
}

// One incremental reconstruction from the best initial pair outside `covered`.
SfmReconstruction GrowModel(const std::vector<ImageFeatures>& feats, const std::vector<VerifiedPair>& pairs, const std::vector<SfmCamera>& cameras,
                            const std::vector<int>& camera_of_image, const MapperOptions& opt, const std::vector<std::string>& names,
                            const std::vector<char>& covered, MapperReport* report) {
  IncrementalMapper mapper(feats, pairs, cameras, camera_of_image, opt, names);
  mapper.InitializeFromBestPair(covered);
  GrowUntilDone(mapper, int(feats.size()), report);
  return mapper.TakeReconstruction();
}

}  // namespace

SfmReconstruction RunIncrementalMapper(const std::vector<ImageFeatures>& feats, const std::vector<VerifiedPair>& pairs,
                                       const std::vector<SfmCamera>& cameras, const std::vector<int>& camera_of_image,
                                       const MapperOptions& opt, const std::vector<std::string>& names, MapperReport* report) {
  // A model that stays small (a wrong or weak initial pair, or a collection in parts) is grown
  // again from the best initial pair outside it, as COLMAP's mapper starts further models; the
  // largest model is kept (lower reprojection error on a tie).
  const int n = int(feats.size());
  std::vector<char> covered;
  SfmReconstruction best;
  MapperReport best_report;
  for (int attempt = 0; attempt < std::max(1, opt.init_attempts); ++attempt) {
    MapperReport rep;
    SfmReconstruction r;
    try {
      r = GrowModel(feats, pairs, cameras, camera_of_image, opt, names, covered, &rep);
    } catch (const Error&) {
      // The first attempt's reason (no pair, no parallax) is the user's, and an interrupt stops
      // the run; later, it means no initial pair is left outside the models so far.
      if (attempt == 0 || Progress::InterruptRequested()) throw;
      break;
    }
    const bool better = attempt == 0 || rep.registered > best_report.registered ||
                        (rep.registered == best_report.registered && rep.final_rmse_px < best_report.final_rmse_px);
    if (attempt > 0)
      spdlog::info("mapper: model {} from another initial pair: {} of {} frames ({} the {} of the best so far)", attempt + 1, rep.registered, n,
                   better ? "kept over" : "fewer than", best_report.registered);
    if (covered.empty()) covered.assign(n, 0);
    for (int i = 0; i < n; ++i) covered[i] |= r.images[i].registered;
    if (better) {
      best = std::move(r);
      best_report = rep;
    }
    if (best_report.registered >= opt.init_retry_below_share * n) break;
  }
  if (report) *report = best_report;
  return best;
}

SfmReconstruction ExtendModel(const std::vector<ImageFeatures>& feats, const std::vector<VerifiedPair>& pairs, const SfmReconstruction& model,
                              const std::vector<int>& camera_of_image, const MapperOptions& opt, const std::vector<std::string>& names,
                              MapperReport* report) {
  IncrementalMapper mapper(feats, pairs, model.cameras, camera_of_image, opt, names);
  mapper.InitializeFromModel(model);
  MapperReport rep;
  GrowUntilDone(mapper, int(feats.size()), &rep);
  if (report) *report = rep;
  return mapper.TakeReconstruction();
}

SfmReconstruction TriangulateWithKnownPoses(const std::vector<ImageFeatures>& feats, const std::vector<VerifiedPair>& pairs,
                                            const std::vector<SfmCamera>& cameras, const std::vector<int>& camera_of_image,
                                            const std::vector<Pose>& camera_to_world, const MapperOptions& opt, MapperReport* report) {
  const int n = int(feats.size());
  SfmReconstruction r = StartReconstruction(feats, pairs, cameras, camera_of_image);
  for (int i = 0; i < n; ++i) {
    const Pose w2c = camera_to_world[i].Inverse();
    r.images[i].q = Eigen::Quaterniond(w2c.R);
    r.images[i].t = w2c.t;
    r.images[i].registered = true;
  }
  BundleOptions b = MakeBundleOptions(opt, opt.ba_max_iterations);
  b.fix_poses = true;
  b.refine_focal = false;
  b.refine_principal_point = false;
  int points = 0;
  for (auto& tr : r.tracks) points += TriangulateTrack(r, tr, opt);
  spdlog::info("known poses: {} of {} tracks triangulated", points, r.tracks.size());
  BundleReport last;
  for (int round = 0; round < 2; ++round) {
    last = BundleAdjust(r, b);
    FilterObservations(r, opt);
    Retriangulate(r, opt);
  }
  last = BundleAdjust(r, b);
  FilterObservations(r, opt);
  if (report) {
    report->registered = n;
    report->unregistered.clear();
    report->final_rmse_px = last.final_rmse_px;
    int pts = 0;
    size_t obs = 0;
    for (const auto& tr : r.tracks)
      if (tr.triangulated) { ++pts; obs += tr.observations.size(); }
    report->points = pts;
    report->mean_track_length = pts ? double(obs) / pts : 0;
  }
  return r;
}

}  // namespace dage
