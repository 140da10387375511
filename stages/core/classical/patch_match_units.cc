#include "stages/core/classical/patch_match_units.h"

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "base/atomic_file.h"
#include "base/content_hash.h"
#include "base/error.h"

namespace dage {
namespace {

constexpr char kMagic[8] = {'D', 'A', 'G', 'E', 'P', 'M', 'U', '1'};

template <typename T>
void WriteVector(std::ofstream& o, const std::vector<T>& v) {
  const uint64_t n = v.size();
  o.write(reinterpret_cast<const char*>(&n), sizeof n);
  o.write(reinterpret_cast<const char*>(v.data()), std::streamsize(n * sizeof(T)));
}

template <typename T>
bool ReadVector(std::ifstream& in, std::vector<T>* v, uint64_t limit) {
  uint64_t n = 0;
  if (!in.read(reinterpret_cast<char*>(&n), sizeof n) || n > limit) return false;
  v->resize(n);
  return bool(in.read(reinterpret_cast<char*>(v->data()), std::streamsize(n * sizeof(T))));
}

}  // namespace

std::string UnitFingerprint::Digest() const { return HashBytes(buf_); }

PatchMatchUnitStore::PatchMatchUnitStore(std::string dir) : dir_(std::move(dir)) {
  if (!dir_.empty()) std::filesystem::create_directories(dir_);
}

std::string PatchMatchUnitStore::Path(const std::string& kind, int frame) const {
  char name[64];
  std::snprintf(name, sizeof name, "/%s_%05d.bin", kind.c_str(), frame);
  return dir_ + name;
}

bool PatchMatchUnitStore::Load(const std::string& kind, int frame, const std::string& fingerprint, DepthNormalMap* map) {
  if (dir_.empty()) return false;
  std::ifstream in(Path(kind, frame), std::ios::binary);
  if (!in) return false;
  char magic[8];
  std::string fp(fingerprint.size(), '\0');
  DepthNormalMap m;
  int32_t wh[2];
  if (!in.read(magic, 8) || std::memcmp(magic, kMagic, 8) != 0) return false;
  if (!in.read(fp.data(), std::streamsize(fp.size())) || fp != fingerprint) return false;
  if (!in.read(reinterpret_cast<char*>(wh), sizeof wh) || wh[0] < 0 || wh[1] < 0) return false;
  const uint64_t pixels = uint64_t(wh[0]) * uint64_t(wh[1]);
  if (!ReadVector(in, &m.depth, pixels) || !ReadVector(in, &m.normal, 3 * pixels) || !ReadVector(in, &m.cost, pixels) ||
      !ReadVector(in, &m.sources, 1 << 20))
    return false;
  m.width = wh[0];
  m.height = wh[1];
  *map = std::move(m);
  ++reused_;
  return true;
}

void PatchMatchUnitStore::Save(const std::string& kind, int frame, const std::string& fingerprint, const DepthNormalMap& map) const {
  if (dir_.empty()) return;
  WriteAtomically(Path(kind, frame), [&](const std::string& tmp) {
    std::ofstream o(tmp, std::ios::binary);
    o.write(kMagic, 8);
    o.write(fingerprint.data(), std::streamsize(fingerprint.size()));
    const int32_t wh[2] = {map.width, map.height};
    o.write(reinterpret_cast<const char*>(wh), sizeof wh);
    WriteVector(o, map.depth);
    WriteVector(o, map.normal);
    WriteVector(o, map.cost);
    WriteVector(o, map.sources);
    if (!o.flush()) Fail(tmp, "cannot be written", "check free disk space under the workspace");
  });
}

}  // namespace dage
