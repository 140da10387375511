// A safetensors file reader (memory-mapped, header validated) and writer, our own: 8-byte
// little-endian header length N, N bytes of JSON {name: {dtype, shape, data_offsets}}, raw data.
// No torch here, so the reader can be fuzzed and used without libtorch.
#pragma once
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace dage::net {

enum class DType { kF32, kF64, kF16, kBF16, kI64, kI32, kU8, kBool };
const char* DTypeName(DType d);
size_t DTypeSize(DType d);

struct TensorView {
  DType dtype = DType::kF32;
  std::vector<int64_t> shape;
  const uint8_t* data = nullptr;
  size_t nbytes = 0;
  int64_t numel() const {
    int64_t n = 1;
    for (auto s : shape) n *= s;
    return n;
  }
};

class SafetensorsFile {
 public:
  // Maps `path` and validates the header: sizes, dtypes, shapes against byte ranges, ranges inside
  // the file and not overlapping. Throws dage::Error naming the file (and the tensor) otherwise.
  static std::unique_ptr<SafetensorsFile> Open(const std::string& path);
  // Parses an in-memory buffer (kept by reference; used by the fuzzer and tests).
  static std::unique_ptr<SafetensorsFile> FromBuffer(const uint8_t* data, size_t size, const std::string& name);
  ~SafetensorsFile();

  const std::map<std::string, TensorView>& tensors() const { return tensors_; }
  const std::map<std::string, std::string>& metadata() const { return metadata_; }
  const TensorView* Find(const std::string& name) const;
  const std::string& path() const { return path_; }

 private:
  SafetensorsFile() = default;
  void Parse(const uint8_t* data, size_t size);
  std::string path_;
  void* map_ = nullptr;
  size_t map_size_ = 0;
  std::map<std::string, TensorView> tensors_;
  std::map<std::string, std::string> metadata_;
};

// Collects tensors (copied) and writes them in name order, atomically (temporary name, rename).
class SafetensorsWriter {
 public:
  void Add(const std::string& name, DType dtype, std::vector<int64_t> shape, const void* data, size_t nbytes);
  void SetMetadata(const std::string& key, const std::string& value) { metadata_[key] = value; }
  bool Has(const std::string& name) const { return entries_.count(name) > 0; }
  void Write(const std::string& path) const;

 private:
  struct Entry {
    DType dtype;
    std::vector<int64_t> shape;
    std::vector<uint8_t> bytes;
  };
  std::map<std::string, Entry> entries_;
  std::map<std::string, std::string> metadata_;
};

}  // namespace dage::net
