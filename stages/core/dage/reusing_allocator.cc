#include "stages/core/dage/reusing_allocator.h"

#include <c10/core/Allocator.h>
#include <c10/core/CPUAllocator.h>

#include <atomic>
#include <cstdlib>
#include <map>
#include <mutex>
#include <new>
#include <unordered_map>
#include <vector>

namespace dage::net {
namespace {

// Blocks below this go to libtorch's own allocator (glibc keeps those in its heap anyway).
constexpr size_t kMinCachedBytes = size_t(1) << 20;
// Large blocks are rounded up to this, so near-equal sizes share a bucket.
constexpr size_t kGranularity = size_t(2) << 20;
constexpr size_t kAlignment = 64;

class ReusingAllocator final : public c10::Allocator {
 public:
  c10::DataPtr allocate(size_t n) const override {
    if (n < kMinCachedBytes) return c10::GetDefaultCPUAllocator()->allocate(n);
    const size_t size = (n + kGranularity - 1) / kGranularity * kGranularity;
    void* p = nullptr;
    {
      std::lock_guard<std::mutex> lock(mu_);
      auto it = free_.find(size);
      if (it != free_.end() && !it->second.empty()) {
        p = it->second.back();
        it->second.pop_back();
        cached_ -= size;
        ++stats_.hits;
      } else {
        ++stats_.misses;
      }
    }
    if (!p) {
      p = std::aligned_alloc(kAlignment, size);
      if (!p) throw std::bad_alloc();
      std::lock_guard<std::mutex> lock(mu_);
      sizes_[p] = size;
    }
    return {p, p, &Release, c10::Device(c10::DeviceType::CPU)};
  }
  c10::DeleterFnPtr raw_deleter() const override { return &Release; }

  static ReusingAllocator& Instance() {
    static ReusingAllocator* a = new ReusingAllocator();  // outlives every tensor
    return *a;
  }
  void SetLimit(size_t bytes) {
    std::lock_guard<std::mutex> lock(mu_);
    limit_ = bytes;
  }
  void SetActive(bool on) { active_ = on; }
  // Frees every cached block (blocks in use stay owned by their tensors).
  void Trim() {
    std::lock_guard<std::mutex> lock(mu_);
    for (auto& [size, list] : free_)
      for (void* p : list) {
        sizes_.erase(p);
        std::free(p);
      }
    free_.clear();
    cached_ = 0;
  }
  ReusingAllocatorStats Stats() const {
    std::lock_guard<std::mutex> lock(mu_);
    ReusingAllocatorStats s = stats_;
    s.cached_bytes = cached_;
    return s;
  }

 private:
  static void Release(void* p) { Instance().Put(p); }
  void Put(void* p) {
    std::lock_guard<std::mutex> lock(mu_);
    const auto it = sizes_.find(p);
    if (it == sizes_.end()) return;  // not ours (cannot happen: our deleter only gets our blocks)
    const size_t size = it->second;
    // Outside a scope (tensors that outlived it) or over the limit: give the block back.
    if (!active_ || cached_ + size > limit_) {
      sizes_.erase(it);
      std::free(p);
      return;
    }
    free_[size].push_back(p);
    cached_ += size;
  }

  mutable std::mutex mu_;
  mutable std::map<size_t, std::vector<void*>> free_;
  mutable std::unordered_map<void*, size_t> sizes_;
  mutable size_t cached_ = 0;
  mutable ReusingAllocatorStats stats_;
  size_t limit_ = size_t(4) << 30;
  std::atomic<bool> active_{false};
};

std::mutex g_scope_mu;
int g_depth = 0;

}  // namespace

ScopedReusingAllocator::ScopedReusingAllocator(size_t max_cached_bytes) {
  std::lock_guard<std::mutex> lock(g_scope_mu);
  ReusingAllocator::Instance().SetLimit(max_cached_bytes);
  previous_ = c10::GetCPUAllocator();
  if (g_depth++ == 0) {
    ReusingAllocator::Instance().SetActive(true);
    c10::SetCPUAllocator(&ReusingAllocator::Instance(), /*priority=*/100);
  }
}

ScopedReusingAllocator::~ScopedReusingAllocator() {
  std::lock_guard<std::mutex> lock(g_scope_mu);
  if (--g_depth == 0) {
    c10::SetCPUAllocator(previous_, /*priority=*/100);
    ReusingAllocator::Instance().SetActive(false);
    ReusingAllocator::Instance().Trim();
  }
}

ReusingAllocatorStats ScopedReusingAllocator::Stats() { return ReusingAllocator::Instance().Stats(); }

}  // namespace dage::net
