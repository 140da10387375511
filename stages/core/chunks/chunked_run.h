// A long sequence reconstructed in overlapping chunks by any core: each chunk is a sub-workspace
// solved by the core on its own (and reused when a killed run is resumed), consecutive chunks are
// joined by Sim(3) over their shared frames (SE(3) for a metric core), loops found by retrieval
// are verified by a loop chunk around both ends, and a Sim(3) pose graph gives one trajectory.
// The result is one prediction, written frame by frame, so memory is bounded by a chunk.
#pragma once
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "scene/frame.h"
#include "scene/prediction.h"
#include "stages/core/chunks/chunk_options.h"

namespace dage {

// What a unit of frames is: a chunk (a contiguous stretch of the sequence, in order) or a loop
// chunk (two short stretches far apart in the sequence that retrieval says see one place).
enum class ChunkUnitKind { kChunk, kLoop };

// Solves a set of frames (images loaded) as the core would solve a whole sequence; report gets
// the core's own report. sequence_index: each frame's index in the whole sequence (what a core
// may key per-frame results by that chunks share, such as features).
using ChunkSolver =
    std::function<Prediction(const std::vector<Frame>& frames, const std::vector<int>& sequence_index, ChunkUnitKind kind, nlohmann::json* report)>;

struct ChunkedRunSetup {
  std::string work_dir;  // the chunks' sub-workspaces: kept across an interrupted run
  std::string out_dir;   // prediction.json and the maps of the joined result
  bool metric = false;   // the core's scale is metric: chunks are joined by SE(3)
  // Chunks solved at once, each with threads_each OpenMP threads (0: unchanged). More than one
  // pays where the core has long serial parts (the classical core's incremental mapping); memory
  // grows with it, so a core whose chunk is sized to the memory (DAGE) keeps one.
  int workers = 1, threads_each = 0;
};

// The chunk size and overlap after the options' automatic values (-1, 0) are resolved.
struct ChunkLayout {
  int size = 0, overlap = 0, loop_min_gap = 0, loop_nms = 0;
};
ChunkLayout ResolveChunkLayout(const ChunkOptions& options, int num_frames);

// How many chunks RunChunked solves for num_frames frames.
int ChunkCount(const ChunkOptions& options, int num_frames);
// Chunk c on its own into its sub-workspace (a unit of work another process may run; RunChunked
// then finds it done). A chunk the core cannot solve leaves that answer for RunChunked to report.
void SolveChunk(const std::vector<Frame>& frames, const ChunkOptions& options, const ChunkSolver& solve, const ChunkedRunSetup& setup, int c);

// frames: without images (each chunk loads its own). Returns the chunk graph for core/report.json;
// its "timing" (seconds per chunk and loop chunk, chunks found done) differs from run to run and
// belongs in core/timing.json.
nlohmann::json RunChunked(const std::vector<Frame>& frames, const ChunkOptions& options, const ChunkSolver& solve, const ChunkedRunSetup& setup);

}  // namespace dage
