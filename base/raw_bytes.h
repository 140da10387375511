// Raw little-endian values in a byte string and back, exactly as computed: what a work unit
// writes for the unit after it, so a value read back is the value another process computed.
#pragma once
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "base/error.h"

namespace dage {

class RawBytesWriter {
 public:
  template <typename T>
  void Put(const T& v) { out_.append(reinterpret_cast<const char*>(&v), sizeof v); }
  template <typename T>
  void PutVector(const std::vector<T>& v) { Put(uint64_t(v.size())), out_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T)); }
  const std::string& str() const { return out_; }

 private:
  std::string out_;
};

// Reads what RawBytesWriter wrote; a short or overlong file fails naming path.
class RawBytesReader {
 public:
  RawBytesReader(std::string data, std::string path) : data_(std::move(data)), path_(std::move(path)) {}
  template <typename T>
  T Get() {
    T v;
    Need(sizeof v);
    std::memcpy(static_cast<void*>(&v), data_.data() + pos_, sizeof v);
    pos_ += sizeof v;
    return v;
  }
  template <typename T>
  std::vector<T> GetVector() {
    const uint64_t n = Get<uint64_t>();
    if (n > (data_.size() - pos_) / sizeof(T)) Corrupt();
    std::vector<T> v(n);
    if (n) std::memcpy(static_cast<void*>(v.data()), data_.data() + pos_, n * sizeof(T));
    pos_ += n * sizeof(T);
    return v;
  }
  void End() const {
    if (pos_ != data_.size()) Corrupt();
  }

 private:
  void Need(size_t n) const {
    if (data_.size() - pos_ < n) Corrupt();
  }
  [[noreturn]] void Corrupt() const { Fail(path_, "is truncated or corrupt", "delete it and re-run its unit"); }
  std::string data_, path_;
  size_t pos_ = 0;
};

}  // namespace dage
