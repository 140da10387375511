// Helpers shared by the libFuzzer targets: a per-process scratch folder (in /dev/shm when
// present) and writing the fuzzer's bytes to files there. Every target accepts dage::Error (the
// readers' clean refusal); anything else escaping, or any sanitizer report, is a finding.
#pragma once
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>
#include <algorithm>

namespace dage::fuzz {

inline const std::string& Scratch() {
  static const std::string dir = [] {
    const std::string base = std::filesystem::exists("/dev/shm") ? "/dev/shm" : std::filesystem::temp_directory_path().string();
    const std::string d = base + "/dage-fuzz-" + std::to_string(getpid());
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

inline void WriteBytes(const std::string& path, const uint8_t* data, size_t size) {
  std::ofstream(path, std::ios::binary | std::ios::trunc).write(reinterpret_cast<const char*>(data), std::streamsize(size));
}

// Splits the input at "\n====\n" separators into up to n parts (missing parts are empty).
inline std::vector<std::string> SplitParts(const uint8_t* data, size_t size, size_t n) {
  const std::string all(reinterpret_cast<const char*>(data), size), sep = "\n====\n";
  std::vector<std::string> parts;
  size_t pos = 0;
  while (parts.size() + 1 < n) {
    const size_t k = all.find(sep, pos);
    if (k == std::string::npos) break;
    parts.push_back(all.substr(pos, k - pos));
    pos = k + sep.size();
  }
  parts.push_back(all.substr(std::min(pos, all.size())));
  parts.resize(n);
  return parts;
}

inline void WriteText(const std::string& path, const std::string& s) { std::ofstream(path, std::ios::binary | std::ios::trunc) << s; }

}  // namespace dage::fuzz
