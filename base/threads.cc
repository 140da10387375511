#include "base/threads.h"

#include <omp.h>
#include <sched.h>

#include <algorithm>
#include <atomic>
#include <opencv2/core.hpp>

namespace dage {
namespace {
std::atomic<int> g_threads{0};
}

void SetWorkerThreads(int n) {
  g_threads = n;
  if (n > 0) {
    omp_set_num_threads(n);
    cv::setNumThreads(n);
  }
}

int WorkerThreads() { return g_threads; }

int UsableCpuCount() {
  cpu_set_t set;
  if (sched_getaffinity(0, sizeof(set), &set) == 0) return std::max(1, CPU_COUNT(&set));
  return std::max(1, omp_get_num_procs());
}

}  // namespace dage
