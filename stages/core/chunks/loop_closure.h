// Loop candidates of a long sequence from image retrieval, and the geometric test that a loop
// chunk must pass before its edge enters the pose graph.
#pragma once
#include <list>
#include <string>
#include <utility>
#include <vector>

#include "scene/frame.h"
#include "scene/prediction.h"
#include "stages/core/chunks/chunk_options.h"
#include "stages/core/classical/features.h"

namespace dage {

// Bag-of-words of every frame over a vocabulary trained on a sample of the frames (images are
// loaded one at a time and only their words kept, so memory stays small for long sequences).
struct RetrievalIndex {
  std::vector<std::vector<int>> words;
  int num_words = 0;
};
RetrievalIndex BuildRetrievalIndex(const std::vector<Frame>& frames, const ChunkOptions& options);

struct LoopCandidate {
  int i = 0, j = 0;         // frame indices, i < j
  float similarity = 0;     // tf-idf score of (i, j)
  float normalised = 0;     // over the score of i with its next frame (DBoW2's normalisation)
};

// Pairs at least min_gap frames apart among each frame's most similar frames, normalised by the
// frame's similarity to its successor, at least min_similarity, then non-maximum suppressed (a
// stronger pair within nms frames at both ends wins); at most max_loops, strongest first.
std::vector<LoopCandidate> FindLoopCandidates(const RetrievalIndex& index, int candidates_per_frame, int min_gap, int nms, double min_similarity,
                                              int max_loops);

// Share of frame b's points that frame a sees at a consistent depth (within depth_tolerance,
// relative), using the poses and pointmaps of one prediction; the larger of both directions.
// -1 when either frame has no pointmap.
double PointmapOverlap(const FramePrediction& a, const FramePrediction& b, double depth_tolerance = 0.05);

// Retrieval-size SIFT features of frames, the most recent `capacity` kept: the loop checks look
// at the same frames again for neighbouring candidates.
class RetrievalFeatures {
 public:
  RetrievalFeatures(const std::vector<Frame>& frames, const ChunkOptions& options, size_t capacity = 64);
  const ImageFeatures& Of(int frame);

 private:
  const std::vector<Frame>& frames_;
  FeatureOptions options_;
  size_t capacity_;
  std::list<std::pair<int, ImageFeatures>> held_;  // most recent first
};

// The most matches that survive two-view verification (fundamental matrix RANSAC on
// retrieval-size SIFT features) between any frame of end_a and any of end_b: the cheap geometric
// check a loop candidate passes before a loop chunk is solved for it. A few frames per end, since
// the two centre frames of a true loop may look at the place from too different angles.
int TwoViewInliers(const std::vector<int>& end_a, const std::vector<int>& end_b, RetrievalFeatures& features);

// Sparse points of a prediction observed in at least one frame of each list.
int SharedTrackPoints(const Prediction& p, const std::vector<int>& frames_a, const std::vector<int>& frames_b);

}  // namespace dage
