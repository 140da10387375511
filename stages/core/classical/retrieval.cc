#include "stages/core/classical/retrieval.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <unordered_map>

#include "base/atomic_file.h"
#include "base/error.h"

namespace dage {
namespace {

float SquaredDistance(const float* a, const float* b, int n) {
  float s = 0;
  for (int i = 0; i < n; ++i) {
    const float d = a[i] - b[i];
    s += d * d;
  }
  return s;
}

constexpr char kMagic[8] = {'D', 'A', 'G', 'E', 'V', 'O', 'C', '1'};

}  // namespace

VocabularyTree VocabularyTree::Train(const cv::Mat& descriptors, int branching, int depth, uint32_t seed) {
  if (descriptors.empty() || descriptors.type() != CV_32F) Fail("vocabulary", "needs float descriptors to train on", "give images with features");
  VocabularyTree t;
  t.nodes_.push_back(Node{});
  t.centres_ = cv::Mat::zeros(1, descriptors.cols, CV_32F);
  cv::setRNGSeed(int(seed));
  t.Split(descriptors, 0, 0, std::max(2, branching), std::max(1, depth));
  return t;
}

void VocabularyTree::Split(const cv::Mat& d, int node, int level, int branching, int depth) {
  // A node becomes a leaf at the last level, or when too few descriptors remain to split.
  if (level == depth || d.rows < 2 * branching) {
    nodes_[node].word = num_words_++;
    return;
  }
  cv::Mat labels, centres;
  cv::kmeans(d, branching, labels, cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 10, 1e-4), 1, cv::KMEANS_PP_CENTERS, centres);
  const int first = int(nodes_.size());
  nodes_[node].first_child = first;
  nodes_[node].num_children = branching;
  for (int c = 0; c < branching; ++c) nodes_.push_back(Node{});
  centres_.push_back(centres);
  std::vector<cv::Mat> parts(branching);
  for (int r = 0; r < d.rows; ++r) parts[labels.at<int>(r)].push_back(d.row(r));
  for (int c = 0; c < branching; ++c) {
    if (parts[c].empty()) parts[c] = cv::Mat(0, d.cols, CV_32F);
    Split(parts[c], first + c, level + 1, branching, depth);
  }
}

int VocabularyTree::Word(const float* desc) const {
  int node = 0;
  while (nodes_[node].first_child >= 0) {
    const Node& n = nodes_[node];
    int best = n.first_child;
    float best_d = SquaredDistance(desc, centres_.ptr<float>(best), centres_.cols);
    for (int c = 1; c < n.num_children; ++c) {
      const float dd = SquaredDistance(desc, centres_.ptr<float>(n.first_child + c), centres_.cols);
      if (dd < best_d) {
        best_d = dd;
        best = n.first_child + c;
      }
    }
    node = best;
  }
  return nodes_[node].word;
}

void VocabularyTree::Write(const std::string& path) const {
  std::string b(kMagic, 8);
  auto put = [&](int32_t v) { b.append(reinterpret_cast<const char*>(&v), 4); };
  put(int32_t(nodes_.size()));
  put(centres_.cols);
  put(num_words_);
  for (const Node& n : nodes_) {
    put(n.first_child);
    put(n.num_children);
    put(n.word);
  }
  for (int r = 0; r < centres_.rows; ++r) b.append(reinterpret_cast<const char*>(centres_.ptr<float>(r)), sizeof(float) * centres_.cols);
  WriteFileAtomically(path, b);
}

VocabularyTree VocabularyTree::Read(const std::string& path) {
  const std::string b = ReadFile(path);
  size_t pos = 8;
  auto get = [&]() {
    if (pos + 4 > b.size()) Fail(path, "is truncated", "delete it; the vocabulary is trained again");
    int32_t v;
    std::memcpy(&v, b.data() + pos, 4);
    pos += 4;
    return v;
  };
  if (b.size() < 8 || std::memcmp(b.data(), kMagic, 8) != 0) Fail(path, "is not a dage vocabulary", "delete it; the vocabulary is trained again");
  VocabularyTree t;
  const int nodes = get(), cols = get();
  t.num_words_ = get();
  if (nodes <= 0 || cols <= 0 || t.num_words_ <= 0) Fail(path, "has an empty vocabulary", "delete it; the vocabulary is trained again");
  t.nodes_.resize(nodes);
  for (Node& n : t.nodes_) {
    n.first_child = get();
    n.num_children = get();
    n.word = get();
    if (n.first_child >= nodes || n.first_child + n.num_children > nodes || n.word >= t.num_words_) Fail(path, "has a corrupt node table", "delete it");
  }
  // The centres: one row per node except the root's (children rows follow the node order).
  const size_t rows = (b.size() - pos) / (sizeof(float) * cols);
  if (rows * sizeof(float) * cols != b.size() - pos || int(rows) != nodes) Fail(path, "has a centre table of the wrong size", "delete it");
  t.centres_ = cv::Mat(int(rows), cols, CV_32F);
  std::memcpy(t.centres_.data, b.data() + pos, rows * cols * sizeof(float));
  return t;
}

VocabularyTree TrainVocabulary(const std::vector<ImageFeatures>& feats, int branching, int depth, int sample_size, uint32_t seed) {
  size_t total = 0;
  for (const auto& f : feats) total += f.descriptors.rows;
  const size_t step = std::max<size_t>(1, total / std::max(1, sample_size));
  cv::Mat sample;
  size_t k = 0;
  for (const auto& f : feats)
    for (int r = 0; r < f.descriptors.rows; ++r, ++k)
      if (k % step == 0) sample.push_back(f.descriptors.row(r));
  return VocabularyTree::Train(sample, branching, depth, seed);
}

std::vector<int> WordsOf(const cv::Mat& descriptors, const VocabularyTree& tree) {
  std::vector<int> w(descriptors.rows);
  for (int r = 0; r < descriptors.rows; ++r) w[r] = tree.Word(descriptors.ptr<float>(r));
  return w;
}

BowVectors TfIdfVectors(const std::vector<std::vector<int>>& words, int num_words) {
  const int n = int(words.size());
  std::vector<std::unordered_map<int, float>> tf(n);
  for (int i = 0; i < n; ++i)
    for (int w : words[i]) tf[i][w] += 1.f;
  std::vector<float> df(num_words, 0.f);
  for (const auto& v : tf)
    for (const auto& [w, c] : v) df[w] += 1.f;
  std::vector<std::vector<std::pair<int, float>>> vec(n);
  for (int i = 0; i < n; ++i) {
    double norm = 0;
    for (auto& [w, c] : tf[i]) {
      c *= std::log(float(n) / df[w]);
      norm += double(c) * c;
    }
    norm = std::sqrt(std::max(norm, 1e-24));
    for (const auto& [w, c] : tf[i]) {
      if (c <= 0) continue;  // a word every image has says nothing
      vec[i].emplace_back(w, float(c / norm));
    }
    std::sort(vec[i].begin(), vec[i].end());
  }
  return vec;
}

std::vector<std::vector<std::pair<int, float>>> MostSimilarByVectors(const BowVectors& vec, int num_words, int k, int min_index_gap) {
  const int n = int(vec.size());
  // An inverted file per word of (image, weight).
  std::vector<std::vector<std::pair<int, float>>> inverted(num_words);
  for (int i = 0; i < n; ++i)
    for (const auto& [w, c] : vec[i]) inverted[w].emplace_back(i, c);
  std::vector<std::vector<std::pair<int, float>>> out(n);
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < n; ++i) {
    std::vector<float> score(n, 0.f);
    for (const auto& [w, c] : vec[i])
      for (const auto& [j, cj] : inverted[w]) score[j] += c * cj;
    std::vector<std::pair<float, int>> ranked;
    for (int j = 0; j < n; ++j)
      if (std::abs(j - i) >= std::max(1, min_index_gap) && score[j] > 0) ranked.emplace_back(-score[j], j);
    const int keep = std::min<int>(k, int(ranked.size()));
    std::partial_sort(ranked.begin(), ranked.begin() + keep, ranked.end());
    for (int q = 0; q < keep; ++q) out[i].emplace_back(ranked[q].second, -ranked[q].first);
  }
  return out;
}

std::vector<float> PairSimilarities(const BowVectors& vec, const std::vector<std::pair<int, int>>& pairs) {
  std::vector<float> out;
  for (const auto& [i, j] : pairs) {
    // Both vectors are sorted by word: a merge.
    float s = 0;
    size_t a = 0, b = 0;
    while (a < vec[i].size() && b < vec[j].size()) {
      if (vec[i][a].first < vec[j][b].first) ++a;
      else if (vec[i][a].first > vec[j][b].first) ++b;
      else s += vec[i][a++].second * vec[j][b++].second;
    }
    out.push_back(s);
  }
  return out;
}

std::vector<std::vector<std::pair<int, float>>> MostSimilarImages(const std::vector<ImageFeatures>& feats, const VocabularyTree& tree, int k) {
  std::vector<std::vector<int>> words(feats.size());
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < int(feats.size()); ++i) words[i] = WordsOf(feats[i].descriptors, tree);
  return MostSimilarByVectors(TfIdfVectors(words, tree.NumWords()), tree.NumWords(), k);
}

}  // namespace dage
