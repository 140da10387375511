#include "stages/mesh/creation_order_arena.h"

#include <sys/mman.h>

namespace dage {
namespace {
thread_local CreationOrderArena* g_current = nullptr;
// The current thread's arena's address range, for Owns(). (The Poisson reconstruction that uses
// an arena allocates and frees its CGAL containers on the thread that made the arena.)
struct Range {
  const char* begin = nullptr;
  const char* end = nullptr;
};
thread_local Range g_range;
}  // namespace

CreationOrderArena::CreationOrderArena(std::size_t reserve_bytes) {
  void* p = mmap(nullptr, reserve_bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
  if (p == MAP_FAILED) return;
  base_ = static_cast<char*>(p);
  size_ = reserve_bytes;
  previous_ = g_current;
  g_current = this;
  g_range = {base_, base_ + size_};
}

CreationOrderArena::~CreationOrderArena() {
  if (!base_) return;
  g_current = previous_;
  g_range = previous_ ? Range{previous_->base_, previous_->base_ + previous_->size_} : Range{};
  munmap(base_, size_);
}

void* CreationOrderArena::Allocate(std::size_t bytes, std::size_t align) {
  CreationOrderArena* a = g_current;
  if (!a) return nullptr;
  const std::size_t start = (a->used_ + align - 1) / align * align;
  if (start + bytes > a->size_) return nullptr;
  a->used_ = start + bytes;
  return a->base_ + start;
}

bool CreationOrderArena::Owns(const void* p) {
  const char* c = static_cast<const char*>(p);
  return c >= g_range.begin && c < g_range.end;
}

}  // namespace dage
