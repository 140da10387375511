#include "base/threads.h"

#include <omp.h>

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

// libgomp counts the CPUs of the process's affinity mask.
int UsableCpuCount() { return std::max(1, omp_get_num_procs()); }

}  // namespace dage
