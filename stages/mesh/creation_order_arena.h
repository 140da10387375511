// CGAL's Compact_container orders handles by address unless its elements carry a time stamp.
// The Poisson function's own triangulation (whose vertex and cell types CGAL fixes) is refined
// in an order that breaks ties by cell handle (Double_map in Poisson_refine_cells_3), so where
// malloc happened to put the container's blocks decided the mesh: the same cloud gave another
// surface after another process history (a run of all stages in one process, or one stage per
// process). Inside a CreationOrderArena every CGAL_ALLOCATOR allocation comes from one bump
// arena, so addresses grow in allocation order and handles compare in the order they were
// created: the mesh depends on the input only.
// Included by the CGAL translation unit before any CGAL header (it defines CGAL_ALLOCATOR).
#pragma once
#include <cstddef>
#include <memory>

namespace dage {

class CreationOrderArena {
 public:
  // Reserves address space (pages are committed as they are touched) and makes the arena the
  // current thread's for CGAL containers; without the reservation it stays inactive.
  explicit CreationOrderArena(std::size_t reserve_bytes);
  ~CreationOrderArena();
  CreationOrderArena(const CreationOrderArena&) = delete;
  CreationOrderArena& operator=(const CreationOrderArena&) = delete;
  bool Active() const { return base_ != nullptr; }
  // From the current thread's arena; nullptr when none is active or it is full.
  static void* Allocate(std::size_t bytes, std::size_t align);
  static bool Owns(const void* p);

 private:
  char* base_ = nullptr;
  std::size_t size_ = 0, used_ = 0;
  CreationOrderArena* previous_ = nullptr;
};

template <class T>
struct CreationOrderAllocator {
  using value_type = T;
  CreationOrderAllocator() = default;
  template <class U>
  CreationOrderAllocator(const CreationOrderAllocator<U>&) {}
  T* allocate(std::size_t n) {
    if (void* p = CreationOrderArena::Allocate(n * sizeof(T), alignof(T))) return static_cast<T*>(p);
    return std::allocator<T>().allocate(n);
  }
  // Arena memory is released with the arena.
  void deallocate(T* p, std::size_t n) {
    if (!CreationOrderArena::Owns(p)) std::allocator<T>().deallocate(p, n);
  }
  template <class U>
  struct rebind {
    using other = CreationOrderAllocator<U>;
  };
  bool operator==(const CreationOrderAllocator&) const { return true; }
  bool operator!=(const CreationOrderAllocator&) const { return false; }
};

}  // namespace dage

#define CGAL_ALLOCATOR(T) ::dage::CreationOrderAllocator<T>
