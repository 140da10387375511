// Options of a chunked reconstruction: a long sequence solved in overlapping chunks by the core,
// the chunks joined by Sim(3) over their shared frames, loops closed through retrieval and a
// Sim(3) pose graph (VGGT-Long's scheme, for any core).
#pragma once
#include <string>

#include "base/options_model.h"

namespace dage {

struct ChunkOptions {
  int size = 0;                     // frames per chunk; 0: automatic (DAGE: from max_memory; classical: one chunk)
  int overlap = -1;                 // frames shared by consecutive chunks; -1: half the chunk
  double max_memory_gib = 0;        // DAGE core: chunk when one pass would need more; 0: half the machine's memory
  // Alignment of two chunks over their shared frames.
  double confidence_quantile = 0.2;  // pixels below this quantile of the pair confidence sqrt(c_a c_b) are left out
  int max_points_per_frame = 4000;   // pointmap samples per shared frame (an even pixel grid)
  double huber_delta = 0.02;         // Huber threshold as a fraction of the points' median depth
  int irls_iterations = 10;
  // Loop closure.
  bool loops = true;
  int loop_candidates = 5;          // most similar frames per frame considered (retrieval)
  double loop_min_similarity = 0.2; // retrieval score in [0, 1], relative to the frame's best match beyond the gap
  int loop_min_gap = -1;            // frames apart for a loop; -1: one chunk
  int loop_nms = -1;                // one loop per this many frames at either end; -1: a quarter chunk
  int loop_context = 5;             // frames taken on each side of both ends into a loop chunk
  int loop_min_inliers = 20;        // two-view verified matches between the two ends before a loop chunk is solved (as --Matching.min_inliers keeps a pair)
  int loop_max_per_chunk = 2;       // accepted loops touching one chunk (each chunk pair gets at most one)
  double loop_min_overlap = 0.3;    // share of one end's points that the other end sees at a consistent depth
  double loop_max_residual = 0.05;  // alignment RMS of a loop end, fraction of the median depth
  int retrieval_max_size = 640;     // px: frames are shrunk to this long side for loop retrieval
  template <class V> void Visit(V&& v) {
    DAGE_OPTION(size, "frames", "Frames per chunk (0: automatic: the DAGE core chunks when one pass would exceed --Chunks.max_memory_gib)");
    DAGE_OPTION(overlap, "frames", "Frames shared by consecutive chunks (-1: half a chunk)");
    DAGE_OPTION(max_memory_gib, "GiB", "Memory budget of one DAGE pass for automatic chunking (0: half the machine's memory)");
    DAGE_OPTION(confidence_quantile, "fraction", "Shared-frame pixels below this quantile of sqrt(conf_a conf_b) are not used for alignment");
    DAGE_OPTION(max_points_per_frame, "count", "Pointmap samples per shared frame in a chunk alignment");
    DAGE_OPTION(huber_delta, "fraction", "Huber threshold of the IRLS alignment, as a fraction of the median point depth");
    DAGE_OPTION(irls_iterations, "count", "IRLS rounds of a chunk alignment");
    DAGE_OPTION(loops, "bool", "Find loops by retrieval, verify them with a loop chunk and close them in the pose graph");
    DAGE_OPTION(loop_candidates, "count", "Most similar frames per frame considered as loop ends");
    DAGE_OPTION(loop_min_similarity, "fraction", "Retrieval similarity a loop candidate needs, relative to the best score among all candidates");
    DAGE_OPTION(loop_min_gap, "frames", "Frames between the two ends of a loop (-1: one chunk)");
    DAGE_OPTION(loop_nms, "frames", "Non-maximum suppression radius of loop candidates (-1: a quarter of a chunk)");
    DAGE_OPTION(loop_context, "frames", "Frames on each side of both ends taken into a loop chunk");
    DAGE_OPTION(loop_min_inliers, "count", "Two-view verified matches a loop candidate's two frames need before a loop chunk is solved for it (0: no check)");
    DAGE_OPTION(loop_max_per_chunk, "count", "Accepted loops touching one chunk; candidates beyond are not verified (one per chunk pair, none between neighbouring chunks)");
    DAGE_OPTION(loop_min_overlap, "fraction", "Share of one loop end's points the other end must see at a consistent depth");
    DAGE_OPTION(loop_max_residual, "fraction", "Largest alignment RMS of a loop end, as a fraction of the median depth");
    DAGE_OPTION(retrieval_max_size, "px", "Long side frames are shrunk to for loop retrieval features");
  }
};

}  // namespace dage
