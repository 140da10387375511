#include "stages/core/dage/params.h"

#include <ATen/CPUGeneratorImpl.h>

#include <cmath>
#include <sstream>

#include "base/error.h"

namespace dage::net {
namespace {

std::string ShapeString(const std::vector<int64_t>& s) {
  std::ostringstream o;
  for (size_t i = 0; i < s.size(); ++i) o << (i ? "x" : "") << s[i];
  return s.empty() ? "scalar" : o.str();
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

std::unique_ptr<ParamStore> ParamStore::FromCheckpoint(const std::string& path) {
  std::unique_ptr<ParamStore> p(new ParamStore(Source::kCheckpoint));
  p->path_ = path;
  p->file_ = SafetensorsFile::Open(path);
  return p;
}

std::unique_ptr<ParamStore> ParamStore::Random(uint64_t seed) {
  std::unique_ptr<ParamStore> p(new ParamStore(Source::kRandom));
  p->gen_ = at::make_generator<at::CPUGeneratorImpl>(seed);
  p->path_ = "random weights (seed " + std::to_string(seed) + ")";
  return p;
}

std::unique_ptr<ParamStore> ParamStore::Meta() {
  std::unique_ptr<ParamStore> p(new ParamStore(Source::kMeta));
  p->path_ = "meta weights";
  return p;
}

at::Tensor ParamStore::Get(const std::string& name, std::vector<int64_t> shape) {
  if (!names_.insert(name).second) throw std::logic_error("parameter declared twice: " + name);
  declared_.push_back({name, shape, true});
  switch (source_) {
    case Source::kCheckpoint: return FromFile(name, shape);
    case Source::kRandom: return RandomTensor(name, shape);
    case Source::kMeta: return at::empty(shape, at::TensorOptions().dtype(at::kFloat).device(at::kMeta));
  }
  return {};
}

void ParamStore::Unused(const std::string& name, std::vector<int64_t> shape) {
  if (!names_.insert(name).second) throw std::logic_error("parameter declared twice: " + name);
  declared_.push_back({name, shape, false});
  if (source_ != Source::kCheckpoint) return;
  // Unused groups are accepted when present, and must still have the official shape when they are.
  const TensorView* v = file_->Find(name);
  if (v && v->shape != shape)
    Fail(path_, "key '" + name + "' has shape " + ShapeString(v->shape) + ", the config expects " + ShapeString(shape),
         "use the config that matches this checkpoint (--config/--section)");
}

at::Tensor ParamStore::FromFile(const std::string& name, const std::vector<int64_t>& shape) {
  const TensorView* v = file_->Find(name);
  if (!v) Fail(path_, "checkpoint lacks key '" + name + "'", "use the official DAGE checkpoint converted with tools/convert_checkpoint.py, and the config that matches it");
  if (v->shape != shape)
    Fail(path_, "key '" + name + "' has shape " + ShapeString(v->shape) + ", the config expects " + ShapeString(shape),
         "use the config that matches this checkpoint (--config/--section)");
  if (v->dtype != DType::kF32)
    Fail(path_, "key '" + name + "' is " + DTypeName(v->dtype) + ", expected F32", "convert the checkpoint to float32 (tools/convert_checkpoint.py does)");
  // Zero-copy view of the read-only mapping (the store, which owns the mapping, lives as long as the
  // model; nothing writes to weights). Copy only when the data is not 4-byte aligned.
  at::Tensor t = at::from_blob(const_cast<uint8_t*>(v->data), shape, at::TensorOptions().dtype(at::kFloat));
  if (reinterpret_cast<uintptr_t>(v->data) % alignof(float)) t = t.clone();
  if (!at::isfinite(t).all().item<bool>())
    Fail(path_, "key '" + name + "' holds NaN or infinite values", "the checkpoint is corrupt: re-download or re-convert it");
  return t;
}

at::Tensor ParamStore::RandomTensor(const std::string& name, const std::vector<int64_t>& shape) {
  const auto opt = at::TensorOptions().dtype(at::kFloat);
  // ImageNet statistics are buffers, not learned: keep the real values.
  if (EndsWith(name, "image_mean")) return at::tensor(std::vector<float>{0.485f, 0.456f, 0.406f}, opt).view({1, 3, 1, 1});
  if (EndsWith(name, "image_std")) return at::tensor(std::vector<float>{0.229f, 0.224f, 0.225f}, opt).view({1, 3, 1, 1});
  at::Tensor t = at::empty(shape, opt);
  const bool is_norm = name.find("norm") != std::string::npos;
  if (EndsWith(name, ".gamma")) {
    t.fill_(0.1);  // LayerScale
  } else if (EndsWith(name, ".bias")) {
    t.normal_(0.0, 0.02, gen_);
  } else if (is_norm && shape.size() == 1) {
    t.normal_(1.0, 0.05, gen_);
  } else if (shape.size() >= 2 && EndsWith(name, ".weight")) {
    const int64_t fan_in = t.numel() / shape[0];
    t.normal_(0.0, 1.0 / std::sqrt(double(std::max<int64_t>(fan_in, 1))), gen_);
  } else {
    t.normal_(0.0, 0.5, gen_);  // tokens, position embeddings
  }
  return t;
}

void ParamStore::Finish() const {
  if (source_ != Source::kCheckpoint) return;
  for (const auto& [name, v] : file_->tensors())
    if (!names_.count(name))
      Fail(path_, "checkpoint has unexpected key '" + name + "'", "use the config that matches this checkpoint (--config/--section), or the official checkpoint");
}

}  // namespace dage::net
