#include "base/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "base/error.h"


namespace dage {
namespace fs = std::filesystem;

void SyncDirectory(const std::string& dir) {
  int fd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}

static void SyncFile(const std::string& path) {
  int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) Fail(path, "cannot reopen for fsync", "check the output folder is writable");
  int rc = ::fsync(fd);
  ::close(fd);
  if (rc != 0) Fail(path, std::string("fsync failed: ") + std::strerror(errno), "check free disk space");
}

namespace {
std::atomic<unsigned long> g_writes{0};
}  // namespace

void WriteAtomically(const std::string& path, const std::function<void(const std::string&)>& write) {
  const fs::path p(path);
  if (p.has_parent_path()) {
    std::error_code ec;
    fs::create_directories(p.parent_path(), ec);
    if (ec) Fail(p.parent_path().string(), "cannot create folder: " + ec.message(), "choose a writable output folder");
  }
  // The temporary keeps the extension (codecs such as cv::imwrite choose by it) and is
  // marked ".tmp-<pid>-<n>" so no reader mistakes it for a finished file.
  const std::string tmp = (p.parent_path() / (p.stem().string() + ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(g_writes++) +
                                              p.extension().string()))
                              .string();
  try {
    write(tmp);
    if (!fs::exists(tmp)) Fail(path, "writer produced no file", "report this as a bug");
    SyncFile(tmp);
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::error_code ec;
    fs::remove(tmp, ec);
    Fail(path, std::string("cannot rename into place: ") + std::strerror(errno), "check the output folder is writable");
  }
  SyncDirectory(p.has_parent_path() ? p.parent_path().string() : ".");
}

void WriteFileAtomically(const std::string& path, const std::string& contents) {
  WriteAtomically(path, [&](const std::string& tmp) {
    std::ofstream f(tmp, std::ios::binary);
    if (!f) Fail(tmp, std::string("cannot open for writing: ") + std::strerror(errno), "check the output folder is writable and not full");
    f.write(contents.data(), contents.size());
    f.flush();
    if (!f) Fail(tmp, "write failed (disk full?)", "free disk space or choose another output folder");
  });
}

std::string ReadFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) Fail(path, "cannot open", "check that the file exists and is readable");
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}


}  // namespace dage
