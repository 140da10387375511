// The one exception type dage throws for bad input: its message is the one line the user sees.
#pragma once
#include <stdexcept>
#include <string>

namespace dage {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

// Throws dage::Error("<path>: <problem>; <fix>") so every message names the file and the fix.
[[noreturn]] inline void Fail(const std::string& path, const std::string& problem, const std::string& fix = "") {
  std::string m = path.empty() ? problem : path + ": " + problem;
  if (!fix.empty()) m += "; " + fix;
  throw Error(m);
}

}  // namespace dage
