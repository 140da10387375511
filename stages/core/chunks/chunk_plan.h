// How a sequence of frames is cut into overlapping chunks.
#pragma once
#include <functional>
#include <vector>

namespace dage {

struct ChunkRange {
  int begin = 0, end = 0;  // frames [begin, end)
  int size() const { return end - begin; }
};

// Chunks of `size` frames, consecutive ones sharing `overlap`, covering [0, n): starts at
// 0, size - overlap, ...; the last chunk ends at n and starts early enough to stay `size` long
// (so it shares more than `overlap` with the one before). One chunk when n <= size.
std::vector<ChunkRange> PlanChunks(int n, int size, int overlap);

// The chunk a frame's output is taken from: of the chunks holding it (and, when given, for which
// usable(chunk, frame) holds), the one where it lies farthest from an edge (so each overlap is
// split in the middle); -1 where none qualifies.
std::vector<int> OwnerChunks(const std::vector<ChunkRange>& chunks, int n, const std::function<bool(int chunk, int frame)>& usable = {});

}  // namespace dage
