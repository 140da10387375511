// PatchMatch's per-frame units on disk, so a killed dense pass resumes where it stopped: each
// reference frame's photometric map, then its geometric map, is written (atomically) under a
// fingerprint of everything it was computed from; a later run with the same fingerprint reads it
// back instead of recomputing it. A fingerprint that differs (other poses, images, sources or
// options) simply misses, so a stale map is never used.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "stages/core/classical/patch_match.h"

namespace dage {

// Builds a fingerprint from raw values (order matters); Digest() is a 128-bit hex string.
class UnitFingerprint {
 public:
  void Add(const void* data, size_t bytes) { buf_.append(static_cast<const char*>(data), bytes); }
  template <typename T>
  void Add(const T& v) { Add(&v, sizeof v); }
  void Add(const std::string& s) { Add(s.size()), Add(s.data(), s.size()); }
  template <typename T>
  void AddVector(const std::vector<T>& v) { Add(v.size()), Add(v.data(), v.size() * sizeof(T)); }
  std::string Digest() const;

 private:
  std::string buf_;
};

class PatchMatchUnitStore {
 public:
  // An empty dir stores nothing (every Load misses, Save does nothing).
  explicit PatchMatchUnitStore(std::string dir);
  // kind: "photometric" or "geometric".
  bool Load(const std::string& kind, int frame, const std::string& fingerprint, DepthNormalMap* map);
  void Save(const std::string& kind, int frame, const std::string& fingerprint, const DepthNormalMap& map) const;
  int Reused() const { return reused_; }

 private:
  std::string Path(const std::string& kind, int frame) const;
  std::string dir_;
  int reused_ = 0;
};

}  // namespace dage
