#include "stages/core/chunks/chunk_plan.h"

#include <algorithm>

#include "base/error.h"

namespace dage {

std::vector<ChunkRange> PlanChunks(int n, int size, int overlap) {
  if (size < 2) Fail("--chunk", "a chunk needs at least 2 frames (got " + std::to_string(size) + ")", "pass --chunk 2 or more");
  if (overlap < 1 || overlap >= size)
    Fail("--overlap", "must be at least 1 and below the chunk size " + std::to_string(size) + " (got " + std::to_string(overlap) + ")",
         "pass an overlap between 1 and " + std::to_string(size - 1));
  std::vector<ChunkRange> out;
  if (n <= size) return {ChunkRange{0, n}};
  const int step = size - overlap;
  for (int b = 0;; b += step) {
    if (b + size >= n) {
      out.push_back({std::max(0, n - size), n});
      break;
    }
    out.push_back({b, b + size});
  }
  return out;
}

std::vector<int> OwnerChunks(const std::vector<ChunkRange>& chunks, int n, const std::function<bool(int, int)>& usable) {
  std::vector<int> owner(n, -1);
  std::vector<int> margin(n, -1);
  for (int c = 0; c < int(chunks.size()); ++c)
    for (int f = chunks[c].begin; f < chunks[c].end; ++f) {
      if (usable && !usable(c, f)) continue;
      // The first chunk's start and the last chunk's end are not edges anyone shares.
      const int left = c == 0 ? n : f - chunks[c].begin, right = c + 1 == int(chunks.size()) ? n : chunks[c].end - 1 - f;
      const int m = std::min(left, right);
      if (m > margin[f]) margin[f] = m, owner[f] = c;
    }
  return owner;
}

}  // namespace dage
