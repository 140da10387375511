#include "stages/core/classical/matching.h"

#include <omp.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/flann.hpp>
#include <set>
#include <spdlog/spdlog.h>

#include "base/error.h"
#include "stages/core/classical/retrieval.h"

namespace dage {
namespace {

// For each row of a, its two nearest rows of b (L2), through a FLANN kd-forest of b.
void Knn2(cv::flann::Index& index_b, const cv::Mat& a, cv::Mat& idx, cv::Mat& dist) {
  index_b.knnSearch(a, idx, dist, 2, cv::flann::SearchParams(64));
}

// Matches a[r] - b[j] that pass the ratio test both ways and are each other's nearest
// neighbour. The reverse search is needed only for the b rows that some a row picked as its
// ratio-passing nearest neighbour (no other b row can end in a match), so only those are
// queried: each FLANN query is independent of the others, so the matches are those of querying
// every row of b, at a fraction of the second direction's cost.
std::vector<std::pair<int, int>> MutualRatioMatches(cv::flann::Index& ia, cv::flann::Index& ib, const cv::Mat& da, const cv::Mat& db,
                                                    double ratio) {
  std::vector<std::pair<int, int>> out;
  if (da.rows < 2 || db.rows < 2) return out;
  cv::Mat i_ab, d_ab;
  Knn2(ib, da, i_ab, d_ab);
  const double r2 = ratio * ratio;  // FLANN L2 returns squared distances
  std::vector<std::pair<int, int>> forward;  // (a row, b row) passing the ratio test a -> b
  std::vector<int> picked(db.rows, -1);      // b row -> its row in the reverse query
  std::vector<int> rows;
  for (int r = 0; r < da.rows; ++r) {
    const int j = i_ab.at<int>(r, 0);
    if (j < 0 || d_ab.at<float>(r, 0) > r2 * d_ab.at<float>(r, 1)) continue;
    forward.emplace_back(r, j);
    if (picked[j] < 0) {
      picked[j] = int(rows.size());
      rows.push_back(j);
    }
  }
  if (rows.empty()) return out;
  cv::Mat queries(int(rows.size()), db.cols, db.type());
  for (size_t k = 0; k < rows.size(); ++k) db.row(rows[k]).copyTo(queries.row(int(k)));
  cv::Mat i_ba, d_ba;
  Knn2(ia, queries, i_ba, d_ba);
  for (const auto& [r, j] : forward) {
    const int q = picked[j];
    if (i_ba.at<int>(q, 0) != r) continue;
    if (d_ba.at<float>(q, 0) > r2 * d_ba.at<float>(q, 1)) continue;
    out.emplace_back(r, j);
  }
  return out;
}
}  // namespace

std::string MatchingModeFor(const MatchingOptions& opt, int n, bool sequential_input) {
  if (opt.mode == "exhaustive" || opt.mode == "sequential" || opt.mode == "retrieval" || opt.mode == "ring") return opt.mode;
  if (opt.mode != "auto") Fail("--Matching.mode", "unknown matching mode '" + opt.mode + "'", "use auto, exhaustive, sequential, retrieval or ring");
  if (n <= opt.exhaustive_max_frames) return "exhaustive";
  return sequential_input ? "sequential" : "retrieval";
}

// Exhaustive does not depend on whether the input is a sequence (that only picks between
// sequential and retrieval).
bool IsExhaustive(const MatchingOptions& opt, int n) { return MatchingModeFor(opt, n, false) == "exhaustive"; }

std::vector<std::pair<int, int>> SelectPairs(const std::vector<ImageFeatures>& feats, const MatchingOptions& opt, bool sequential_input) {
  const int n = int(feats.size());
  const std::string mode = MatchingModeFor(opt, n, sequential_input);
  std::set<std::pair<int, int>> pairs;
  if (mode == "exhaustive") {
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j) pairs.insert({i, j});
    return {pairs.begin(), pairs.end()};
  }
  if (mode == "ring") {
    // A closed ring or turntable in file-name order: each view with its neighbours on both sides,
    // across the seam between the last and the first.
    for (int i = 0; i < n; ++i)
      for (int d = 1; d <= std::min(opt.sequential_window, n / 2); ++d) {
        const int j = (i + d) % n;
        if (j != i) pairs.insert({std::min(i, j), std::max(i, j)});
      }
    return {pairs.begin(), pairs.end()};
  }
  const bool sequential = mode == "sequential";
  if (sequential)
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j <= std::min(n - 1, i + opt.sequential_window); ++j) pairs.insert({i, j});
  const int k = sequential ? opt.loop_candidates : opt.retrieval_neighbours;
  if (k > 0 && n > 2) {
    // A vocabulary tree over these images' descriptors; each image gets its most similar images
    // (outside the window for a sequence: loop candidates).
    const VocabularyTree tree = TrainVocabulary(feats, opt.vocabulary_branching, opt.vocabulary_depth, opt.vocabulary_sample, 1);
    const int extra = sequential ? 2 * opt.sequential_window : 0;  // the window's own frames come back first
    const auto similar = MostSimilarImages(feats, tree, k + extra);
    for (int i = 0; i < n; ++i) {
      int taken = 0;
      for (const auto& [j, score] : similar[i]) {
        if (taken >= k) break;
        if (sequential && std::abs(i - j) <= opt.sequential_window) continue;
        pairs.insert({std::min(i, j), std::max(i, j)});
        ++taken;
      }
    }
    spdlog::info("matching: {} mode, vocabulary of {} words, {} pairs ({} images, {} neighbours each)", mode, tree.NumWords(), pairs.size(), n, k);
  }
  return {pairs.begin(), pairs.end()};
}

std::vector<ImageFeatures> PinholeFeatures(const std::vector<ImageFeatures>& feats, const std::vector<SfmCamera>& cams, const std::vector<int>& cam_of) {
  std::vector<ImageFeatures> out = feats;
  for (size_t i = 0; i < feats.size(); ++i)
    for (auto& kp : out[i].keypoints) kp = cams[cam_of[i]].Undistort(kp);
  return out;
}

// Guided matching (as COLMAP's guided_matching): with the pair's epipolar geometry known, each
// keypoint is compared only with the keypoints of the other image within max_error_px of its
// epipolar line (checked both ways), and the ratio and mutual tests run among those. Far fewer
// candidates compete, so a view change that defeats the global ratio test (30 degrees around a
// rounded, weakly textured object) still yields matches, and tracks reach a third view.
std::vector<std::pair<int, int>> GuidedMatches(const ImageFeatures& fa, const ImageFeatures& fb, const Eigen::Matrix3d& F, double max_error_px,
                                               double ratio) {
  const int na = int(fa.keypoints.size()), nb = int(fb.keypoints.size());
  constexpr float kInf = std::numeric_limits<float>::infinity();
  // Best and second-best descriptor distances (squared) per keypoint, within the band.
  std::vector<int> best_a(na, -1), best_b(nb, -1);
  std::vector<float> d1a(na, kInf), d2a(na, kInf), d1b(nb, kInf), d2b(nb, kInf);
  std::vector<Eigen::Vector3d> xb(nb);
  for (int k = 0; k < nb; ++k) xb[k] = fb.keypoints[k].homogeneous();
  auto offer = [](int cand, float d, int* best, float* d1, float* d2) {
    if (d < *d1) {
      *d2 = *d1;
      *d1 = d;
      *best = cand;
    } else if (d < *d2) {
      *d2 = d;
    }
  };
  const Eigen::Matrix3d Ft = F.transpose();
  for (int a = 0; a < na; ++a) {
    const Eigen::Vector3d xa = fa.keypoints[a].homogeneous();
    Eigen::Vector3d l = F * xa;  // epipolar line of a in image b
    const double ln = std::hypot(l.x(), l.y());
    if (ln < 1e-12) continue;
    l /= ln;
    const float* da = fa.descriptors.ptr<float>(a);
    for (int b = 0; b < nb; ++b) {
      if (std::abs(l.dot(xb[b])) > max_error_px) continue;
      Eigen::Vector3d lb = Ft * xb[b];  // epipolar line of b in image a
      const double lbn = std::hypot(lb.x(), lb.y());
      if (lbn < 1e-12 || std::abs(lb.dot(xa)) > max_error_px * lbn) continue;
      const float* db = fb.descriptors.ptr<float>(b);
      float d = 0;
      for (int c = 0; c < 128; ++c) {
        const float e = da[c] - db[c];
        d += e * e;
      }
      offer(b, d, &best_a[a], &d1a[a], &d2a[a]);
      offer(a, d, &best_b[b], &d1b[b], &d2b[b]);
    }
  }
  const float r2 = float(ratio * ratio);
  std::vector<std::pair<int, int>> out;
  for (int a = 0; a < na; ++a) {
    const int b = best_a[a];
    if (b < 0 || best_b[b] != a) continue;
    if (d1a[a] > r2 * d2a[a] || d1b[b] > r2 * d2b[b]) continue;
    out.emplace_back(a, b);
  }
  return out;
}

std::vector<VerifiedPair> MatchAndVerify(const std::vector<ImageFeatures>& feats, const std::vector<std::pair<int, int>>& pairs,
                                         const std::vector<Eigen::Matrix3d>& K, bool focal_known, const MatchingOptions& opt) {
  const int n = int(feats.size());
  // FLANN's randomised trees draw from the calling thread's cv::theRNG() (std::rand() in other
  // OpenCV builds), whose state depends on whatever ran before in the process: build them one by
  // one from a fixed seed so matching (and the whole reconstruction) is the same on every run.
  // Only the images these pairs name (a block of pairs matched on its own); each image's trees
  // depend on its own seed alone, so a block gets the trees the whole set would.
  std::vector<char> used(n, 0);
  for (const auto& [i, j] : pairs) used[i] = used[j] = 1;
  std::vector<std::unique_ptr<cv::flann::Index>> index(n);
  for (int i = 0; i < n; ++i) {
    if (!used[i]) continue;
    cvflann::seed_random(1000u + unsigned(i));
    if (feats[i].descriptors.rows >= 2)
      index[i] = std::make_unique<cv::flann::Index>(feats[i].descriptors, cv::flann::KDTreeIndexParams(4), cvflann::FLANN_DIST_L2);
  }
  const bool exhaustive = IsExhaustive(opt, n);
  std::vector<VerifiedPair> result(pairs.size());
  std::vector<char> keep(pairs.size(), 0);
#pragma omp parallel for schedule(dynamic, 1)
  for (long p = 0; p < long(pairs.size()); ++p) {
    const int i = pairs[p].first, j = pairs[p].second;
    if (!index[i] || !index[j]) continue;
    auto m = MutualRatioMatches(*index[i], *index[j], feats[i].descriptors, feats[j].descriptors, opt.ratio);
    if (int(m.size()) < opt.min_matches) continue;
    std::vector<cv::Point2d> a, b;
    for (auto& [x, y] : m) {
      a.emplace_back(feats[i].keypoints[x].x(), feats[i].keypoints[x].y());
      b.emplace_back(feats[j].keypoints[y].x(), feats[j].keypoints[y].y());
    }
    cv::Mat mask, Fcv;
    if (focal_known) {
      // Five-point RANSAC in normalised coordinates (one focal per image allowed).
      std::vector<cv::Point2d> na, nb;
      for (size_t k = 0; k < a.size(); ++k) {
        na.emplace_back((a[k].x - K[i](0, 2)) / K[i](0, 0), (a[k].y - K[i](1, 2)) / K[i](1, 1));
        nb.emplace_back((b[k].x - K[j](0, 2)) / K[j](0, 0), (b[k].y - K[j](1, 2)) / K[j](1, 1));
      }
      const double thr = opt.max_error_px / std::sqrt(K[i](0, 0) * K[j](0, 0));
      cv::Mat E = cv::findEssentialMat(na, nb, cv::Mat::eye(3, 3, CV_64F), cv::RANSAC, opt.confidence, thr, mask);
      if (E.rows != 3 || E.cols != 3) continue;
      Eigen::Matrix3d Ee;
      cv::cv2eigen(E, Ee);
      result[p].F = K[j].inverse().transpose() * Ee * K[i].inverse();
    } else {
      Fcv = cv::findFundamentalMat(a, b, cv::FM_RANSAC, opt.max_error_px, opt.confidence, 10000, mask);
      if (Fcv.rows != 3 || Fcv.cols != 3) continue;
      cv::cv2eigen(Fcv, result[p].F);
    }
    // Matches one homography explains, for every pair (the mapper ranks initial pairs by the
    // matches no homography explains; planar or rotation-only pairs are told apart by it).
    {
      cv::Mat hmask;
      cv::Mat H = cv::findHomography(a, b, cv::RANSAC, opt.max_error_px * 2, hmask, 2000, opt.confidence);
      if (!H.empty()) result[p].homography_inliers = cv::countNonZero(hmask);
    }
    result[p].i = i;
    result[p].j = j;
    for (size_t k = 0; k < m.size(); ++k)
      if (mask.at<uchar>(int(k))) result[p].matches.push_back(m[k]);
    const size_t verified = result[p].matches.size();
    // (Only with known focal lengths: a fundamental matrix from few inliers is loose enough
    // for wrong matches to fit its epipolar lines.)
    // (And only for small sets matched exhaustively, where views are few and far apart and every
    // link counts: in a video's sequential window the neighbours already share plenty, and the
    // extra matches moved 7-Scenes' poses enough to cost 1.5 points of dense coverage.)
    if (focal_known && exhaustive && int(verified) >= opt.min_inliers && int(verified) < opt.guided_max_inliers) {
      // The guided matches replace the verified ones (they include them, up to a few that lose
      // the ratio test against a closer neighbour on the line).
      auto guided = GuidedMatches(feats[i], feats[j], result[p].F, opt.max_error_px, opt.ratio);
      if (guided.size() > verified) result[p].matches = std::move(guided);
    }
    keep[p] = int(result[p].matches.size()) >= opt.min_inliers;
    spdlog::debug("match {}-{}: {} putative, {} inliers, {} after guided matching, {} homography", i, j, m.size(), verified, result[p].matches.size(),
                  result[p].homography_inliers);
  }
  std::vector<VerifiedPair> out;
  for (size_t p = 0; p < pairs.size(); ++p)
    if (keep[p]) out.push_back(std::move(result[p]));
  return out;
}

double EstimateFocalFromFundamentals(const std::vector<VerifiedPair>& pairs, double cx, double cy, double f_min, double f_max) {
  if (pairs.empty()) return 0.0;
  // Weight pairs by inliers; use the strongest 40 pairs.
  // Planar scenes and pure rotations leave F ill-determined: use pairs that a homography does
  // not explain (COLMAP's two-view classification uses the same ratio).
  std::vector<const VerifiedPair*> ps;
  for (const auto& p : pairs)
    if (p.homography_inliers < 0.7 * p.matches.size()) ps.push_back(&p);
  if (ps.size() < 3) return 0.0;
  std::sort(ps.begin(), ps.end(), [](auto* a, auto* b) { return a->matches.size() > b->matches.size(); });
  if (ps.size() > 40) ps.resize(40);
  const int steps = 200;
  double best_f = 0, best_cost = 1e30;
  for (int s = 0; s <= steps; ++s) {
    const double f = f_min * std::pow(f_max / f_min, double(s) / steps);
    Eigen::Matrix3d Kf;
    Kf << f, 0, cx, 0, f, cy, 0, 0, 1;
    std::vector<double> costs;
    for (auto* p : ps) {
      const Eigen::Matrix3d E = Kf.transpose() * p->F * Kf;
      Eigen::JacobiSVD<Eigen::Matrix3d> svd(E);
      const auto sv = svd.singularValues();
      if (sv(0) <= 0) continue;
      costs.push_back((sv(0) - sv(1)) / (sv(0) + sv(1)));
    }
    if (costs.empty()) continue;
    std::nth_element(costs.begin(), costs.begin() + costs.size() / 2, costs.end());
    const double c = costs[costs.size() / 2];
    if (c < best_cost) {
      best_cost = c;
      best_f = f;
    }
  }
  return best_f;
}

}  // namespace dage
