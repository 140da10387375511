// Content digests: XXH3-128 (xxHash), a fast streaming non-cryptographic hash, as lowercase hex.
// Used for output checksums in the manifest and for the contents of external inputs in stage
// keys. A cache keyed by (size, mtime, inode) spares re-reading a large unchanged input.
#pragma once
#include <nlohmann/json.hpp>
#include <string>

namespace dage {

std::string HashBytes(const std::string& data);
// Digest of a file's bytes, streamed; throws dage::Error naming the file when it cannot be read.
std::string HashFile(const std::string& path);

// Remembers file digests by absolute path with the (size, mtime, inode) they had; a file whose
// triple is unchanged is not read again. Stored as JSON (in the manifest).
class FileHashCache {
 public:
  FileHashCache() = default;
  explicit FileHashCache(nlohmann::json entries) : entries_(std::move(entries)) {}
  std::string Hash(const std::string& path);
  const nlohmann::json& Entries() const { return entries_; }

 private:
  nlohmann::json entries_ = nlohmann::json::object();
};

// Digest of what a path holds: a file's bytes, or for a folder every regular file below it
// (relative names and contents, sorted), or "absent" when nothing is there. Names outside the
// file itself (its absolute path) do not enter, so moving an unchanged input keeps the digest.
std::string HashPathContents(const std::string& path, FileHashCache* cache);

}  // namespace dage
