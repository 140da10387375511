// Image retrieval for unordered collections, as COLMAP's vocab_tree_matcher: a vocabulary tree
// (hierarchical k-means over root-SIFT descriptors, Nister and Stewenius 2006), tf-idf weighted
// bag-of-words vectors scored through an inverted file, and each image's most similar images.
// Matching those pairs only costs N k pair verifications instead of N^2 / 2.
#pragma once
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "stages/core/classical/features.h"

namespace dage {

class VocabularyTree {
 public:
  // Trains on a sample of the descriptors (rows, CV_32F): `branching` clusters per node,
  // `depth` levels, so up to branching^depth words. Deterministic for a given seed.
  static VocabularyTree Train(const cv::Mat& descriptors, int branching, int depth, uint32_t seed);
  // The leaf (word) a descriptor falls into, by descending to the nearest child at every level.
  int Word(const float* descriptor) const;
  int NumWords() const { return num_words_; }
  // Binary file: header, then the node table and the centres (float32).
  void Write(const std::string& path) const;
  static VocabularyTree Read(const std::string& path);

 private:
  struct Node {
    int first_child = -1;  // index into nodes_ of the first of its children (-1: a leaf)
    int num_children = 0;
    int word = -1;         // leaves only
  };
  void Split(const cv::Mat& descriptors, int node, int level, int branching, int depth);
  std::vector<Node> nodes_;
  cv::Mat centres_;  // one row per node (the root's is unused)
  int num_words_ = 0;
};

// For every image, the k most similar other images (similarity in [0, 1], most similar first).
std::vector<std::vector<std::pair<int, float>>> MostSimilarImages(const std::vector<ImageFeatures>& feats, const VocabularyTree& tree, int k);

// The words of an image's descriptors (rows, CV_32F).
std::vector<int> WordsOf(const cv::Mat& descriptors, const VocabularyTree& tree);

// tf-idf weighted, L2-normalised bag-of-words vectors of images from their words (sorted by word).
using BowVectors = std::vector<std::vector<std::pair<int, float>>>;
BowVectors TfIdfVectors(const std::vector<std::vector<int>>& words, int num_words);

// The same ranking from the images' vectors, scored through an inverted file. Images closer than
// min_index_gap in index (|i - j| < gap) are not ranked, so a sequence's loop candidates are not
// drowned by its neighbours.
std::vector<std::vector<std::pair<int, float>>> MostSimilarByVectors(const BowVectors& vectors, int num_words, int k, int min_index_gap = 1);

// Similarity of image pairs (i, j): the scores MostSimilarByVectors ranks.
std::vector<float> PairSimilarities(const BowVectors& vectors, const std::vector<std::pair<int, int>>& pairs);

// A vocabulary for these images: descriptors sampled evenly (at most sample_size), then trained.
VocabularyTree TrainVocabulary(const std::vector<ImageFeatures>& feats, int branching, int depth, int sample_size, uint32_t seed);

}  // namespace dage
