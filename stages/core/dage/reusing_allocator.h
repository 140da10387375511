// A CPU allocator for libtorch that keeps freed large blocks and hands them out again, so the
// network's activations (the same shapes block after block and frame after frame) reuse memory
// that is already mapped. glibc serves blocks over 32 MiB by mmap and returns them by munmap,
// and every reuse then faults each page in anew; at full size that was about a third of the time.
#pragma once
#include <cstddef>

namespace c10 {
struct Allocator;
}

namespace dage::net {

struct ReusingAllocatorStats {
  size_t hits = 0, misses = 0, cached_bytes = 0;
};

// Installs the reusing allocator as libtorch's CPU allocator while in scope (nests; the previous
// allocator comes back at the end, and cached blocks are released).
class ScopedReusingAllocator {
 public:
  explicit ScopedReusingAllocator(size_t max_cached_bytes = size_t(4) << 30);
  ~ScopedReusingAllocator();
  ScopedReusingAllocator(const ScopedReusingAllocator&) = delete;
  ScopedReusingAllocator& operator=(const ScopedReusingAllocator&) = delete;
  static ReusingAllocatorStats Stats();

 private:
  c10::Allocator* previous_ = nullptr;
};

}  // namespace dage::net
