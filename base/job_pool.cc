#include "base/job_pool.h"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace dage {

void RunJobs(int n, int workers, int threads_each, const std::function<void(int)>& job) {
  if (n <= 0) return;
  workers = std::max(1, std::min(workers, n));
  if (workers == 1) {
    for (int k = 0; k < n; ++k) job(k);
    return;
  }
  std::atomic<int> next{0};
  std::atomic<bool> failed{false};
  std::mutex mu;
  int failed_index = n;
  std::exception_ptr error;
  auto work = [&] {
    // A new thread starts with OpenMP's default team size (all cores), not the caller's.
    if (threads_each > 0) omp_set_num_threads(threads_each);
    for (;;) {
      if (failed) return;
      const int k = next++;
      if (k >= n) return;
      try {
        job(k);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mu);
        if (k < failed_index) failed_index = k, error = std::current_exception();
        failed = true;
      }
    }
  };
  std::vector<std::thread> pool;
  for (int w = 0; w < workers; ++w) pool.emplace_back(work);
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace dage
