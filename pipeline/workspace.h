// The workspace folder: one sub-folder per stage and manifest.json recording, for each stage,
// its parameters, input key, version, status and output files with checksums.
#pragma once
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/content_hash.h"

namespace dage {

// 2: XXH3-128 checksums, recorded options and input digests.
constexpr int kManifestVersion = 2;

class Workspace {
 public:
  // Opens (creating if needed) the workspace at root. Refuses a manifest written by a newer
  // dage (its format may differ) with an error naming the file.
  explicit Workspace(std::string root);

  const std::string& Root() const { return root_; }
  std::string Dir(const std::string& stage) const { return root_ + "/" + stage; }

  // True when the stage finished with this key and every recorded output still has its checksum.
  bool IsUpToDate(const std::string& stage, const std::string& key) const;
  // Records a finished stage; outputs are paths relative to the root. Writes the manifest.
  // params: the stage's options; inputs: digests of the external inputs they name.
  // units: the stage's unit records when its units ran as separate processes (units.h).
  void MarkDone(const std::string& stage, const std::string& key, const nlohmann::json& params, const nlohmann::json& inputs,
                const std::vector<std::string>& outputs, double seconds = 0.0, const nlohmann::json& units = nullptr);
  // A disabled stage: it has no key and no outputs.
  void MarkSkipped(const std::string& stage, const std::string& why);
  void MarkFailed(const std::string& stage, const std::string& message);
  // Digest of a stage's recorded output checksums ("" when the stage has not run).
  std::string OutputDigest(const std::string& stage) const;
  std::string Status(const std::string& stage) const;
  const nlohmann::json& Manifest() const { return manifest_; }
  // Digests of external inputs by (size, mtime, inode), kept in the manifest between runs.
  FileHashCache& HashCache() { return hash_cache_; }

 private:
  void Save();
  std::string root_;
  nlohmann::json manifest_;
  FileHashCache hash_cache_;
};

// Lists every file (relative paths) under root/stage, sorted, excluding temporaries.
std::vector<std::string> ListStageFiles(const std::string& root, const std::string& stage);

}  // namespace dage
