// Integer voxel cells as exact hash-map keys: three 64-bit indices compared in full, so cells
// far apart never share a key (a packed 21-bit-per-axis key wraps every 2^21 voxels).
#pragma once
#include <cmath>
#include <cstddef>
#include <cstdint>

namespace dage {

struct VoxelCell {
  int64_t x = 0, y = 0, z = 0;
  bool operator==(const VoxelCell& o) const { return x == o.x && y == o.y && z == o.z; }
  // The cell holding (px, py, pz) for voxels of size 1 / inv_size.
  static VoxelCell Of(double px, double py, double pz, double inv_size) {
    return {int64_t(std::floor(px * inv_size)), int64_t(std::floor(py * inv_size)), int64_t(std::floor(pz * inv_size))};
  }
};

struct VoxelCellHash {
  size_t operator()(const VoxelCell& c) const {
    // Large odd multipliers (as in Teschner et al.'s spatial hashing), mixed into 64 bits.
    uint64_t h = uint64_t(c.x) * 0x9E3779B97F4A7C15ull;
    h ^= uint64_t(c.y) * 0xC2B2AE3D27D4EB4Full + (h << 6) + (h >> 2);
    h ^= uint64_t(c.z) * 0x165667B19E3779F9ull + (h << 6) + (h >> 2);
    return size_t(h);
  }
};

}  // namespace dage
