#include "base/content_hash.h"

#include <sys/stat.h>
#include <xxhash.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <vector>

#include "base/error.h"

namespace dage {
namespace fs = std::filesystem;

namespace {
std::string Hex(const XXH128_hash_t& h) {
  char b[33];
  std::snprintf(b, sizeof b, "%016llx%016llx", (unsigned long long)h.high64, (unsigned long long)h.low64);
  return b;
}
}  // namespace

std::string HashBytes(const std::string& data) { return Hex(XXH3_128bits(data.data(), data.size())); }

std::string HashFile(const std::string& path) {
  std::unique_ptr<FILE, int (*)(FILE*)> f(std::fopen(path.c_str(), "rb"), &std::fclose);
  if (!f) Fail(path, "cannot be read", "check that it exists and is readable");
  std::unique_ptr<XXH3_state_t, XXH_errorcode (*)(XXH3_state_t*)> st(XXH3_createState(), &XXH3_freeState);
  XXH3_128bits_reset(st.get());
  std::vector<char> buf(1 << 20);
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), f.get())) > 0) XXH3_128bits_update(st.get(), buf.data(), n);
  if (std::ferror(f.get())) Fail(path, "read error", "check the file system");
  return Hex(XXH3_128bits_digest(st.get()));
}

std::string FileHashCache::Hash(const std::string& path) {
  struct stat sb {};
  const std::string abs = fs::absolute(path).lexically_normal().string();
  if (::stat(abs.c_str(), &sb) != 0) Fail(path, "cannot be read", "check that it exists and is readable");
  const nlohmann::json stamp = {(long long)sb.st_size, (long long)sb.st_mtim.tv_sec, (long long)sb.st_mtim.tv_nsec, (long long)sb.st_ino};
  if (entries_.contains(abs)) {
    const auto& e = entries_[abs];
    if (e.is_object() && e.value("stamp", nlohmann::json()) == stamp && e.contains("hash") && e["hash"].is_string())
      return e["hash"].get<std::string>();
  }
  const std::string h = HashFile(abs);
  entries_[abs] = {{"stamp", stamp}, {"hash", h}};
  return h;
}

std::string HashPathContents(const std::string& path, FileHashCache* cache) {
  std::error_code ec;
  auto file_hash = [&](const std::string& p) { return cache ? cache->Hash(p) : HashFile(p); };
  if (path.empty() || !fs::exists(path, ec)) return "absent";
  if (fs::is_regular_file(path, ec)) return file_hash(path);
  if (!fs::is_directory(path, ec)) Fail(path, "is neither a file nor a folder", "give a file or a folder");
  std::vector<std::string> rel;
  for (auto it = fs::recursive_directory_iterator(path, fs::directory_options::skip_permission_denied, ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec))
    if (it->is_regular_file(ec)) rel.push_back(fs::relative(it->path(), path).string());
  if (ec) Fail(path, "cannot be listed: " + ec.message(), "check the folder's permissions");
  std::sort(rel.begin(), rel.end());
  std::string listing;
  for (const auto& r : rel) listing += r + '\0' + file_hash((fs::path(path) / r).string()) + '\n';
  return HashBytes(listing);
}

}  // namespace dage
