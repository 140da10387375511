// The DAGE core's memory model for automatic chunking (no libtorch needed to evaluate it).
#include <unistd.h>

#include <algorithm>
#include <filesystem>

#include "stages/core/dage_core.h"

namespace dage {

int DageFramesWithinMemory(const DageCoreOptions& opt, double budget_gib) {
  constexpr double kGiB = 1024.0 * 1024.0 * 1024.0;
  if (!(budget_gib > 0)) {
    const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGE_SIZE);
    budget_gib = pages > 0 && page > 0 ? 0.5 * double(pages) * double(page) / kGiB : 8.0;
  }
  std::error_code ec;
  const double weights = opt.weights.empty() ? 0.0 : double(std::filesystem::file_size(opt.weights, ec)) / kGiB;
  const double left = budget_gib - (ec ? 0.0 : weights) - 1.5;
  return std::max(2, int(left / 0.15));
}

}  // namespace dage
