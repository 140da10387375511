// The parameter store every block takes its weights from, by the official checkpoint key names.
// Three sources: a safetensors checkpoint (strict: a missing, unexpected, mis-shaped, non-fp32 or
// non-finite tensor is an error naming the key), seeded random weights (tests, benchmarks), or
// shape-only "meta" tensors (checking the key list of the full-size model without 5 GB of RAM).
#pragma once
#include <ATen/ATen.h>

#include <memory>
#include <set>
#include <string>
#include <vector>

#include "export/safetensors.h"

namespace dage::net {

struct DeclaredParam {
  std::string name;
  std::vector<int64_t> shape;
  bool used_at_inference;
};

class ParamStore {
 public:
  enum class Source { kCheckpoint, kRandom, kMeta };
  static std::unique_ptr<ParamStore> FromCheckpoint(const std::string& path);
  static std::unique_ptr<ParamStore> Random(uint64_t seed);
  static std::unique_ptr<ParamStore> Meta();

  // A tensor used at inference.
  at::Tensor Get(const std::string& name, std::vector<int64_t> shape);
  // A tensor the official checkpoint holds but inference does not use (accepted and ignored).
  void Unused(const std::string& name, std::vector<int64_t> shape);
  // After the model is built: with a checkpoint, every key in the file must have been declared.
  void Finish() const;

  const std::vector<DeclaredParam>& declared() const { return declared_; }
  Source source() const { return source_; }
  const std::string& path() const { return path_; }

 private:
  explicit ParamStore(Source s) : source_(s) {}
  at::Tensor FromFile(const std::string& name, const std::vector<int64_t>& shape);
  at::Tensor RandomTensor(const std::string& name, const std::vector<int64_t>& shape);

  Source source_;
  std::string path_;
  std::unique_ptr<SafetensorsFile> file_;
  at::Generator gen_;
  std::vector<DeclaredParam> declared_;
  std::set<std::string> names_;
};

}  // namespace dage::net
