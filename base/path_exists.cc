#include "base/path_exists.h"

#include <filesystem>
#include <system_error>

namespace dage {

bool PathExists(const std::string& path) {
  std::error_code ec;
  return std::filesystem::exists(path, ec) && !ec;
}

}  // namespace dage
