#include "export/safetensors.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <nlohmann/json.hpp>

#include "base/atomic_file.h"
#include "base/error.h"

namespace dage::net {

namespace {
struct DTypeInfo {
  const char* name;
  DType type;
  size_t size;
};
constexpr DTypeInfo kDTypes[] = {{"F32", DType::kF32, 4}, {"F64", DType::kF64, 8}, {"F16", DType::kF16, 2},
                                 {"BF16", DType::kBF16, 2}, {"I64", DType::kI64, 8}, {"I32", DType::kI32, 4},
                                 {"U8", DType::kU8, 1},     {"BOOL", DType::kBool, 1}};
// A header larger than this is not a checkpoint header (the official one is ~150 KiB).
constexpr uint64_t kMaxHeaderBytes = 100ull << 20;
}  // namespace

const char* DTypeName(DType d) {
  for (const auto& i : kDTypes)
    if (i.type == d) return i.name;
  return "?";
}
size_t DTypeSize(DType d) {
  for (const auto& i : kDTypes)
    if (i.type == d) return i.size;
  return 0;
}

std::unique_ptr<SafetensorsFile> SafetensorsFile::Open(const std::string& path) {
  std::unique_ptr<SafetensorsFile> f(new SafetensorsFile());
  f->path_ = path;
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) Fail(path, "cannot open the safetensors file", "check the path (convert an official .pt checkpoint with tools/convert_checkpoint.py)");
  struct stat st {};
  if (fstat(fd, &st) != 0 || st.st_size < 8) {
    ::close(fd);
    Fail(path, "file is too short to be a safetensors file (truncated?)", "re-download or re-convert the checkpoint");
  }
  f->map_size_ = static_cast<size_t>(st.st_size);
  f->map_ = mmap(nullptr, f->map_size_, PROT_READ, MAP_PRIVATE, fd, 0);
  ::close(fd);
  if (f->map_ == MAP_FAILED) {
    f->map_ = nullptr;
    Fail(path, "cannot memory-map the file", "check free address space and permissions");
  }
  f->Parse(static_cast<const uint8_t*>(f->map_), f->map_size_);
  return f;
}

std::unique_ptr<SafetensorsFile> SafetensorsFile::FromBuffer(const uint8_t* data, size_t size, const std::string& name) {
  std::unique_ptr<SafetensorsFile> f(new SafetensorsFile());
  f->path_ = name;
  f->Parse(data, size);
  return f;
}

SafetensorsFile::~SafetensorsFile() {
  if (map_) munmap(map_, map_size_);
}

const TensorView* SafetensorsFile::Find(const std::string& name) const {
  auto it = tensors_.find(name);
  return it == tensors_.end() ? nullptr : &it->second;
}

void SafetensorsFile::Parse(const uint8_t* data, size_t size) {
  const std::string fix = "re-download or re-convert the checkpoint";
  if (size < 8) Fail(path_, "file is too short to be a safetensors file (truncated?)", fix);
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | data[i];
  if (n > kMaxHeaderBytes || n > size - 8) Fail(path_, "safetensors header length " + std::to_string(n) + " exceeds the file (truncated or not safetensors)", fix);
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(reinterpret_cast<const char*>(data) + 8, reinterpret_cast<const char*>(data) + 8 + n);
  } catch (const std::exception& e) {
    Fail(path_, std::string("safetensors header is not valid JSON (") + e.what() + ")", fix);
  }
  if (!header.is_object()) Fail(path_, "safetensors header is not a JSON object", fix);
  const uint8_t* base = data + 8 + n;
  const uint64_t data_size = size - 8 - n;
  std::vector<std::pair<uint64_t, uint64_t>> ranges;
  for (auto it = header.begin(); it != header.end(); ++it) {
    if (it.key() == "__metadata__") {
      if (!it->is_object()) Fail(path_, "__metadata__ is not an object", fix);
      for (auto m = it->begin(); m != it->end(); ++m)
        if (m->is_string()) metadata_[m.key()] = m->get<std::string>();
      continue;
    }
    const std::string where = "tensor '" + it.key() + "'";
    const auto& e = it.value();
    if (!e.is_object() || !e.contains("dtype") || !e.contains("shape") || !e.contains("data_offsets") || !e["dtype"].is_string() ||
        !e["shape"].is_array() || !e["data_offsets"].is_array() || e["data_offsets"].size() != 2)
      Fail(path_, where + " has a malformed header entry", fix);
    TensorView v;
    bool known = false;
    for (const auto& d : kDTypes)
      if (e["dtype"].get<std::string>() == d.name) v.dtype = d.type, known = true;
    if (!known) Fail(path_, where + " has unknown dtype " + e["dtype"].get<std::string>(), fix);
    uint64_t numel = 1;
    for (const auto& s : e["shape"]) {
      if (!s.is_number_unsigned()) Fail(path_, where + " has a negative or non-integer dimension", fix);
      const uint64_t d = s.get<uint64_t>();
      if (d != 0 && numel > (uint64_t(1) << 48) / d) Fail(path_, where + " has an absurd shape", fix);
      numel *= d;
      v.shape.push_back(static_cast<int64_t>(d));
    }
    const auto& off = e["data_offsets"];
    if (!off[0].is_number_unsigned() || !off[1].is_number_unsigned()) Fail(path_, where + " has invalid data offsets", fix);
    const uint64_t b = off[0].get<uint64_t>(), end = off[1].get<uint64_t>();
    if (b > end || end > data_size)
      Fail(path_, where + " lies outside the file (data ends at " + std::to_string(data_size) + " bytes; truncated?)", fix);
    if (end - b != numel * DTypeSize(v.dtype))
      Fail(path_, where + " holds " + std::to_string(end - b) + " bytes but its shape and dtype need " + std::to_string(numel * DTypeSize(v.dtype)), fix);
    v.data = base + b;
    v.nbytes = end - b;
    if (v.nbytes) ranges.emplace_back(b, end);
    tensors_[it.key()] = v;
  }
  std::sort(ranges.begin(), ranges.end());
  for (size_t i = 1; i < ranges.size(); ++i)
    if (ranges[i].first < ranges[i - 1].second) Fail(path_, "two tensors overlap in the data section", fix);
}

void SafetensorsWriter::Add(const std::string& name, DType dtype, std::vector<int64_t> shape, const void* data, size_t nbytes) {
  Entry e{dtype, std::move(shape), {}};
  e.bytes.assign(static_cast<const uint8_t*>(data), static_cast<const uint8_t*>(data) + nbytes);
  entries_[name] = std::move(e);
}

void SafetensorsWriter::Write(const std::string& path) const {
  nlohmann::ordered_json header;
  if (!metadata_.empty()) {
    nlohmann::ordered_json m;
    for (const auto& [k, v] : metadata_) m[k] = v;
    header["__metadata__"] = m;
  }
  uint64_t offset = 0;
  for (const auto& [name, e] : entries_) {
    header[name] = {{"dtype", DTypeName(e.dtype)}, {"shape", e.shape}, {"data_offsets", {offset, offset + e.bytes.size()}}};
    offset += e.bytes.size();
  }
  std::string h = header.dump();
  while (h.size() % 8) h.push_back(' ');
  std::string out(8, '\0');
  const uint64_t n = h.size();
  for (int i = 0; i < 8; ++i) out[i] = static_cast<char>((n >> (8 * i)) & 0xff);
  out += h;
  out.reserve(out.size() + offset);
  for (const auto& [name, e] : entries_) out.append(reinterpret_cast<const char*>(e.bytes.data()), e.bytes.size());
  WriteFileAtomically(path, out);
}

}  // namespace dage::net
