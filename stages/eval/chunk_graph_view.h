// The eval report's view of a chunked reconstruction (core/report.json's "chunk_graph"): the
// aligned trajectory coloured by the chunk each frame came from, the accepted loop edges drawn
// between their two frames, each join's residual, and the loops with the reason any was rejected.
#pragma once
#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace dage {

struct ChunkGraphView {
  int chunks = 0;
  int loops_accepted = 0, loops_rejected = 0;
  // One series per chunk: indices into the centres given to MakeChunkGraphView.
  std::vector<std::vector<int>> centres_of_chunk;
  // Accepted loops as pairs of centre indices (both ends registered and aligned).
  std::vector<std::pair<int, int>> loop_edges;
};

// `centres_frame` gives, for each aligned centre, its frame's index in the prediction.
ChunkGraphView MakeChunkGraphView(const nlohmann::json& graph, const std::vector<int>& centres_frame);

// HTML: the coloured trajectory (top view), a colour bar, join residuals, the loop table.
std::string ChunkGraphSection(const nlohmann::json& graph, const ChunkGraphView& view, const std::vector<Eigen::Vector3d>& centres,
                              const std::string& units);

}  // namespace dage
