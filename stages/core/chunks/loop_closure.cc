#include "stages/core/chunks/loop_closure.h"

#include <algorithm>
#include <cmath>
#include <unordered_set>

#include "export/frames_io.h"
#include "stages/core/classical/features.h"
#include "stages/core/classical/matching.h"
#include "stages/core/classical/retrieval.h"

namespace dage {
namespace {

FeatureOptions RetrievalFeatureOptions(const ChunkOptions& o) {
  FeatureOptions f;
  f.max_features = 1500;
  f.max_image_size = o.retrieval_max_size;
  return f;
}

ImageFeatures FeaturesOf(const Frame& f, const FeatureOptions& fo) {
  return ExtractFeatures(f.image.empty() ? LoadFrameImage(f) : f.image, fo);
}

}  // namespace

RetrievalFeatures::RetrievalFeatures(const std::vector<Frame>& frames, const ChunkOptions& o, size_t capacity)
    : frames_(frames), options_(RetrievalFeatureOptions(o)), capacity_(std::max<size_t>(1, capacity)) {}

const ImageFeatures& RetrievalFeatures::Of(int frame) {
  for (auto it = held_.begin(); it != held_.end(); ++it)
    if (it->first == frame) {
      held_.splice(held_.begin(), held_, it);
      return held_.front().second;
    }
  if (held_.size() >= capacity_) held_.pop_back();
  held_.emplace_front(frame, FeaturesOf(frames_.at(frame), options_));
  return held_.front().second;
}

int TwoViewInliers(const std::vector<int>& end_a, const std::vector<int>& end_b, RetrievalFeatures& features) {
  std::vector<ImageFeatures> feats;
  for (int f : end_a) feats.push_back(features.Of(f));
  for (int f : end_b) feats.push_back(features.Of(f));
  std::vector<std::pair<int, int>> pairs;
  for (int i = 0; i < int(end_a.size()); ++i)
    for (int j = 0; j < int(end_b.size()); ++j) pairs.push_back({i, int(end_a.size()) + j});
  const std::vector<Eigen::Matrix3d> K(feats.size(), Eigen::Matrix3d::Identity());  // unused: the focal is not assumed
  int best = 0;
  for (const auto& v : MatchAndVerify(feats, pairs, K, false, MatchingOptions{})) best = std::max(best, int(v.matches.size()));
  return best;
}

RetrievalIndex BuildRetrievalIndex(const std::vector<Frame>& frames, const ChunkOptions& o) {
  RetrievalIndex index;
  const int n = int(frames.size());
  if (n == 0) return index;
  const FeatureOptions fo = RetrievalFeatureOptions(o);
  // The vocabulary from at most 200 frames spread over the sequence (a fixed-size sample).
  const int train_frames = std::min(n, 200), step = std::max(1, n / train_frames);
  std::vector<int> sampled;
  for (int i = 0; i < n; i += step) sampled.push_back(i);
  std::vector<ImageFeatures> sample(sampled.size());
#pragma omp parallel for schedule(dynamic, 1)
  for (int k = 0; k < int(sampled.size()); ++k) sample[k] = FeaturesOf(frames[sampled[k]], fo);
  const VocabularyTree tree = TrainVocabulary(sample, 10, 4, 100000, 1u);
  index.num_words = tree.NumWords();
  index.words.resize(n);
  // The sampled frames' words from the features already in hand, the others' computed one by one
  // (so memory holds the sample, not the sequence).
  std::vector<int> sample_of(n, -1);
  for (int k = 0; k < int(sampled.size()); ++k) sample_of[sampled[k]] = k;
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < n; ++i)
    index.words[i] = WordsOf(sample_of[i] >= 0 ? sample[sample_of[i]].descriptors : FeaturesOf(frames[i], fo).descriptors, tree);
  return index;
}

std::vector<LoopCandidate> FindLoopCandidates(const RetrievalIndex& index, int k, int min_gap, int nms, double min_similarity, int max_loops) {
  const int n = int(index.words.size());
  std::vector<LoopCandidate> all;
  if (n < 2) return all;
  const BowVectors vectors = TfIdfVectors(index.words, index.num_words);
  const auto similar = MostSimilarByVectors(vectors, index.num_words, k, min_gap);
  // Each frame's score with its successor (its predecessor for the last): what an image that
  // surely overlaps scores, so a loop's score is read against the frame's own texture.
  std::vector<std::pair<int, int>> next;
  for (int i = 0; i < n; ++i) next.emplace_back(i, i + 1 < n ? i + 1 : i - 1);
  const std::vector<float> reference = PairSimilarities(vectors, next);
  for (int i = 0; i < n; ++i)
    for (const auto& [j, s] : similar[i]) {
      if (j <= i) continue;  // each pair once (its smaller index ranks it)
      LoopCandidate c{i, j, s, reference[i] > 0 ? float(s / reference[i]) : 0.f};
      if (c.normalised >= min_similarity) all.push_back(c);
    }
  std::sort(all.begin(), all.end(), [](const LoopCandidate& a, const LoopCandidate& b) {
    return a.normalised != b.normalised ? a.normalised > b.normalised : std::make_pair(a.i, a.j) < std::make_pair(b.i, b.j);
  });
  std::vector<LoopCandidate> kept;
  for (const auto& c : all) {
    bool suppressed = false;
    for (const auto& q : kept) suppressed |= std::abs(q.i - c.i) < nms && std::abs(q.j - c.j) < nms;
    if (!suppressed) kept.push_back(c);
    if (max_loops > 0 && int(kept.size()) >= max_loops) break;
  }
  return kept;
}

namespace {
double DirectedOverlap(const FramePrediction& a, const FramePrediction& b, double tol) {
  const int W = b.points.cols, H = b.points.rows;
  const int stride = std::max(1, int(std::sqrt(double(W) * H / 2000.0)));
  int valid = 0, seen = 0;
  for (int y = stride / 2; y < H; y += stride)
    for (int x = stride / 2; x < W; x += stride) {
      if (!(b.confidence.at<float>(y, x) > 0)) continue;
      const cv::Vec3f p = b.points.at<cv::Vec3f>(y, x);
      if (!(std::isfinite(p[2]) && p[2] > 0)) continue;
      ++valid;
      const Eigen::Vector3d xa = a.pose.WorldToCamera(b.pose.CameraToWorld(Eigen::Vector3d(p[0], p[1], p[2])));
      if (!(xa.z() > 0) || !a.intrinsics.InLensField(xa)) continue;
      const Eigen::Vector2d uv = a.intrinsics.ProjectWithLens(xa);
      const int u = int(std::lround(uv.x())), v = int(std::lround(uv.y()));
      if (u < 0 || v < 0 || u >= a.points.cols || v >= a.points.rows) continue;
      if (!(a.confidence.at<float>(v, u) > 0)) continue;
      const float za = a.points.at<cv::Vec3f>(v, u)[2];
      if (std::isfinite(za) && std::abs(za - xa.z()) <= tol * za) ++seen;
    }
  return valid > 0 ? double(seen) / valid : 0.0;
}
}  // namespace

double PointmapOverlap(const FramePrediction& a, const FramePrediction& b, double tol) {
  if (a.points.empty() || b.points.empty() || !a.registered || !b.registered) return -1.0;
  return std::max(DirectedOverlap(a, b, tol), DirectedOverlap(b, a, tol));
}

int SharedTrackPoints(const Prediction& p, const std::vector<int>& fa, const std::vector<int>& fb) {
  const std::unordered_set<int> A(fa.begin(), fa.end()), B(fb.begin(), fb.end());
  int n = 0;
  for (const auto& sp : p.sparse.points) {
    bool in_a = false, in_b = false;
    for (const auto& te : sp.track) in_a |= A.count(te.frame) > 0, in_b |= B.count(te.frame) > 0;
    n += in_a && in_b;
  }
  return n;
}

}  // namespace dage
